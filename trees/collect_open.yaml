# Data collection with Stage 2's states: the paper's policy (trees/collect.yaml), and
# when the UV frame shows an upward opening, also Stage 2's actions on it.
#
#   each step:  keep the state (CaptureSample)
#               off centre?         -> Recenter first (RecentreGuard)
#               upward opening?     -> one of Dilate, Rotate (minor axis -> horizontal), Shake
#               else area > S ?     -> one of Rotate, Shake, Fold, Compress + Flip, Flip
#               else                -> one of Rotate, Shake, Compress + Flip
#   after the last step: keep the last state.
#
# Why: the paper's policy has no Dilate, so a bag opened wide (A_CH >= A2, the states the
# tree's "opening ready?" question is asked of after each Dilate) is rare in its data:
# 5 of 430 validation frames of a 2,000-sample collection in the simulator (twenty-fifth
# note). Shake stays in the upward branch so opened states are also closed again.
# Everything else is as in trees/collect.yaml.
version: 1

parameters:
  # Primitives per episode (the collector resets the bag between episodes).
  steps: 10
  # "When the bag area exceeds a threshold": the paper gives no value; Stage 1's S^(1).
  S_large: 0.55
  # The tree's upward-opening thresholds (Stage 1's A1 and E1).
  A1: 0.15
  E1: 4.5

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
                  name: Upward opening
                  memory: true
                  children:
                    - {type: UpwardOpening, name: Upward opening?, min_hull_area: $A1, max_elongation: $E1}
                    - type: FailureIsSuccess
                      name: Any end is a step (open)
                      child:
                        type: RandomChoice
                        name: Dilate, Rotate or Shake
                        children:
                          - {type: Dilate, name: Dilate the opening}
                          - {type: Rotate, name: Align minor axis, mode: align_minor_axis}
                          - {type: Shake, name: Shake from the boundary (open), grasp: boundary}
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
