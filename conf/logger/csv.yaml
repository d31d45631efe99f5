# CSV logger (always works, offline): <run dir>/csv/metrics.csv.
csv:                            # logger key (several loggers may be active, see many.yaml)
  _target_: ntt.lit.csv_logger.ResumableCSVLogger  # Lightning CSVLogger whose metrics.csv survives resume=true
  save_dir: ${paths.output_dir} # the run directory
  name: ""                      # no extra level
  version: csv                  # fixed sub-directory, so a resumed run appends to the same file
