# AD-MLP ("Is Ego Status All You Need?"): an MLP from ego_history (4 x 3) + ego_status (3) to the plan; ignores the scene.
# LEAK (EGO STATUS): its inputs are the ego's own motion, which alone scores well on open-loop L2. A baseline, not a planner to deploy.
_target_: ntt.model.planner.EgoMLPPlanner  # the class
hidden_dim: 256                 # width of the hidden layers (independent of the encoder width D)
num_layers: 3                   # Linear layers (>= 2): (Linear + LayerNorm + ReLU) x (num_layers - 1), then Linear to k x 2
use_ego_status: true            # LEAK switch: also read ego_status (speed, accel, yaw rate); false: the past poses only
num_steps: 6                    # k plan waypoints (0.5 s apart)
