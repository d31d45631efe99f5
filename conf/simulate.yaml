# ntt-sim: drive a planner in closed loop through the held-out procedural towns (ntt.sim).
#   ntt-sim ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt     # the checkpoint's planner
#   ntt-sim ckpt_path=<perception ckpt> planner=nav_follow                    # a rule-based planner on its data
#   ntt-sim planner=const_vel sim.num_routes=10                               # rule-based: no checkpoint needed
#   ntt-sim planner=expert sim.traffic=log                                    # the expert's log through the tracker
#   ntt-sim planner=pdm_closed                                                # PDM-Closed, the rule-based reference
# The checkpoint's saved config may name only ntt classes (checked before anything is built).
defaults:                       # composition order (later entries override earlier ones)
  - paths: default              # where logs live (conf/paths)
  - hydra: default              # run directory layout (conf/hydra)
  - data: null                  # null: the checkpoint's data config (without one: conf/data/procedural)
  - sim: default                # routes, re-planning, traffic, tracker (conf/sim)
  - _self_

task_name: sim                  # first level of the run directory
ckpt_path: null                 # the checkpoint whose model drives (null: planner= must be rule-based)
planner: null                   # null: the checkpoint's planner; const_vel | nav_follow | pdm_closed | expert need no checkpoint;
                                # another conf/model/planner name swaps it into the checkpoint's model (as ntt-eval)
allow_untrained_planner: false  # true: run a learnt planner the checkpoint did not train (as ntt-eval)
name: sim                       # names the run directory (with the traffic mode and the seed)
seed: 0                         # seed_everything before the simulation
run_name: ${name}_${sim.traffic}_seed${seed}  # run directory name (deterministic)
device: cpu                     # torch device of the planner (cpu, cuda)
progress: true                  # rich progress bar over the simulated steps
animate: 3                      # GIFs of this many worst routes by CLS (worst<k>_route<i>.gif in the run directory)
perturbation:                   # test-time navigation-path error (ntt.planning.nav_perturb.NavPerturbation), drawn once per route
  lateral_m: 0.0                # lateral bias (m), side drawn per route
  longitudinal_m: 0.0           # shift along the path (m)
  drop_points: 0                # interior path points replaced by interpolation
  wrong_turn: false             # mirror the route's next turn (or add one)
  exit_swap: false              # the path through another exit of the route's first junction, the whole drive
  seed: 0                       # seeds the per-route choices
