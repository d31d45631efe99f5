"""nuScenes itself, read through nuscenes-devkit (the optional extra ``ntt[nuscenes]``)."""
