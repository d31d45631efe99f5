# Paper-sized procedural data set: nuScenes' split sizes (700 train / 150 val scenes of 20 s,
# ~34 samples each), test also 150 scenes from the held-out style. Use: data=procedural_paper.
defaults:
  - procedural                  # everything else as conf/data/procedural.yaml
  - _self_

name: procedural_paper          # its own cache folder
num_train: 700                  # scenarios (nuScenes train: 700 scenes)
num_val: 150                    # (nuScenes val: 150 scenes)
num_test: 150                   # held-out town style
