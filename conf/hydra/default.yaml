# Hydra's own settings: deterministic run directories (resume=true reruns into the same one).
run:                            # single runs
  dir: ${paths.log_dir}/${task_name}/${run_name}  # single run: logs/train/<name>_seed<seed>
sweep:                          # multiruns (-m)
  dir: ${paths.log_dir}/${task_name}/multirun/${name}  # multirun: one folder per sweep (results.csv / .md there)
  subdir: ${hydra.job.num}      # one folder per job: its index in the sweep (the same command -> the same folders;
                                # the job's overrides are in <job>/.hydra/overrides.yaml and the results table)
job:                            # per-job settings
  chdir: false                  # stay in the launch directory
job_logging:                    # python logging of the job
  handlers:                     # logging handlers
    file:                       # the file handler
      filename: ${hydra:runtime.output_dir}/${task_name}.log  # the log file of the run
