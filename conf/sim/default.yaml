# A closed-loop run (ntt.sim.config.SimConfig reads every key; ntt-sim sim.<key>=...).
num_routes: 50                  # routes: scenario i of the split's seeds (seed_base[split] + i), i < num_routes
split: test                     # the data config's split whose towns are driven (test: the held-out style)
route_s: 20.0                   # simulated time per route (s), after 1.5 s of logged history
replan_s: 0.5                   # the planner runs every replan_s (s; a multiple of 0.1 in [0.1, 1.0])
traffic: reactive               # reactive: vehicles react to the ego; log: everything replays the expert's log (CLS-NR)
tracker: lqr                    # lqr: LQR tracker + kinematic bicycle (scored runs); perfect: teleport onto the plan (debugging)
cover_margin: 20.0              # the observation's static raster covers this much more around the logged drive (m)
