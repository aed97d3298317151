# Side Ins. (Chen et al., ICRA 2023, Table I tier 2; Supplement, Experiment Details): a
# tier-2 baseline for a bag lying on its side.
#
#   "we apply the Pin-Pull primitive to the opening of the bag. In particular, we choose
#   the pin position as the center of the rim farther from the bag center, and the pull
#   position as the midpoint between the center of the rim closer to the bag center and
#   the bag center. The intention is to pin the bottom layer of the bag while pulling the
#   top layer of the bag in order to separate the two layers of the bag and create a
#   sideways-facing opening. The robot then attempts to insert the object from the side,
#   regardless of whether the two layers have been truly separated or not, since the
#   overhead camera cannot tell this."
#
#   * PinPull with aim: side_opening (the points above; the left gripper pulls and keeps
#     holding the top layer up);
#   * SideInsert, one object per action (the right gripper: the objects lie on its side),
#     each pushed in level through the rim toward the bag centre;
#   * then AutoBag's formal lift: the left Pin-Pull is skipped (the left gripper already
#     holds the bag, by its top layer), the right one pulls the free handle, Lift.
#
# No opening check and no retry: the paper's baseline tries once. A Pin-Pull or an
# insertion that fails goes straight to the lift, as AutoBag's GiveUp does. The parameters
# (objects, lift_attempts) are trees/autobag.yaml's, included. docs/baselines.md.
version: 1

include: [../autobag.yaml]

tree:
  type: Sequence
  name: Side Ins.
  memory: true
  children:
    - type: Selector
      name: Open sideways and insert, or give up
      memory: true
      children:
        - type: Sequence
          name: Open sideways and insert
          memory: true
          children:
            - type: PinPull
              name: Pin the bottom layer, pull the top layer
              pull_arm: left
              aim: side_opening
            - type: Repeat
              name: Insert the objects from the side
              num_success: $objects
              child:
                type: SideInsert
                name: Side-insert next object
                count: $objects
        - type: GiveUp
          name: Go to lift
          reason: top layer not pulled, or an object not inserted from the side
    - type: Retry
      name: Lift, again after a dropped grasp
      num_failures: $lift_attempts
      child:
        type: Sequence
        name: Lift the bag
        memory: true
        children:
          - type: PinPull
            name: Pin-Pull left handle
            pull_arm: left
          - type: PinPull
            name: Pin-Pull right handle
            pull_arm: right
          - type: Lift
            name: Lift
