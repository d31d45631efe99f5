# L_map: Hungarian-matched map instances, focal loss on classes + L1 on points (MapTR / VAD).
map_detection:                  # term name
  _target_: ntt.losses.map_loss.MapDetectionLoss  # the class
  class_orders: [line, line, polygon, line]  # point-order equivalence per class (polygon: any start)
  cls_weight: 2.0               # focal classification sub-term weight (and matching cost)
  pts_weight: 5.0               # L1 point sub-term weight (and matching cost)
  gamma: 2.0                    # focal gamma
  alpha: 0.25                   # focal alpha of the matching cost
  no_object_weight: 1.0         # focal weight of the no-object class
  proposal_heat_weight: 1.0     # heatmap sub-term of the dense proposals (map_prop_heat; with model.map_decoder.proposals)
  proposal_pts_weight: 5.0      # point sub-term of the dense proposals (map_prop_pts; normalized L1, as pts_weight)
  proposal_sigma: 2.0           # Gaussian radius (m) of the proposal heatmap targets around each element's anchor
