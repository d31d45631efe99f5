# CSV logger (always works, offline): <run dir>/csv/metrics.csv.
csv:                            # logger key (several loggers may be active, see many.yaml)
  _target_: lightning.pytorch.loggers.CSVLogger  # the class
  save_dir: ${paths.output_dir} # the run directory
  name: ""                      # no extra level
  version: csv                  # fixed sub-directory, so a resumed run appends to the same file
