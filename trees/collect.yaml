# Self-supervised data collection (Method, "Self-Supervised Learning for Perception"):
# the robot drives the bag into diverse states with its primitives and keeps a regular
# and a UV frame of each state. Run it with `autobag-bt collect` (which gives the
# CaptureSample leaves their dataset); the frames it decides on are segmented from the
# UV frame (`--perception uv`), as on the paper's robot.
#
#   each step:  keep the state (CaptureSample)
#               off centre?  -> Recenter first (RecentreGuard)
#               area > S ?   -> one of Rotate, Shake, Fold, Compress + Flip, Flip
#               else         -> one of Rotate, Shake, Compress + Flip
#   after the last step: keep the last state.
#
# The draws are RandomChoice nodes, seeded from the episode's seed. Grasp points follow
# the Appendix's data-collection rules: Rotate uniformly on the bag (with a uniform
# rotation), Shake and Fold uniformly on the boundary, Compress uniformly on the bag,
# Flip at the ends of the bag. A primitive that fails or is refused still ends its step.
version: 1

parameters:
  # Primitives per episode (the collector resets the bag between episodes).
  steps: 10
  # "When the bag area exceeds a threshold": the paper gives no value; Stage 1's S^(1).
  S_large: 0.55

tree:
  type: Sequence
  name: Collect
  memory: true
  children:
    - type: Repeat
      name: Steps
      num_success: $steps
      child:
        type: Sequence
        name: One step
        memory: true
        children:
          - {type: CaptureSample, name: Keep this state}
          - type: RecentreGuard
            name: Recentre if off centre
            child:
              type: Selector
              name: By bag area
              memory: true
              children:
                - type: Sequence
                  name: Large bag
                  memory: true
                  children:
                    - type: Inverter
                      name: Area above S?
                      child: {type: BagAreaBelow, name: Area below S?, threshold: $S_large}
                    - type: FailureIsSuccess
                      name: Any end is a step
                      child:
                        type: RandomChoice
                        name: Rotate, Shake, Fold, Compress or Flip
                        children:
                          - {type: Rotate, name: Rotate anywhere, mode: random}
                          - {type: Shake, name: Shake from the boundary, grasp: boundary}
                          - {type: Fold, name: Fold from the boundary}
                          - type: Sequence
                            name: Compress, then Flip
                            memory: true
                            children:
                              - {type: Compress, name: Compress anywhere, grasp: uniform}
                              - {type: Flip, name: Flip after Compress}
                          - {type: Flip, name: Flip}
                - type: FailureIsSuccess
                  name: Any end is a step (small)
                  child:
                    type: RandomChoice
                    name: Rotate, Shake or Compress
                    children:
                      - {type: Rotate, name: Rotate anywhere (small), mode: random}
                      - {type: Shake, name: Shake from the boundary (small), grasp: boundary}
                      - type: Sequence
                        name: Compress, then Flip (small)
                        memory: true
                        children:
                          - {type: Compress, name: Compress anywhere (small), grasp: uniform}
                          - {type: Flip, name: Flip after Compress (small)}
    - {type: CaptureSample, name: Keep the last state}
