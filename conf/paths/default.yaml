# Where things live. Relative to the repository root unless NTT_ROOT is set.
root_dir: ${oc.env:NTT_ROOT,${ntt_repo_root:}}  # the repository root (resolver from ntt.cli)
data_dir: ${paths.root_dir}/data  # generated data sets, caches
log_dir: ${paths.root_dir}/logs   # every run: ${paths.log_dir}/${task_name}/${run_name}
output_dir: ${hydra:runtime.output_dir}  # this run's directory (set by Hydra)
