# Handles (Chen et al., ICRA 2023, Table I tier 2; Supplement, Experiment Details): a
# tier-2 baseline that opens the bag in midair.
#
#   "the robot first grasps the two handles, one in each gripper. It then lifts the bag in
#   midair and performs two sequences of dynamic actions. It first shakes the bag in the
#   horizontal left-right direction 2 times. [...] The robot then flings the bag
#   vertically 3 times. This action allows the air to come into the bag opening and
#   inflate the bag. Then, the robot's right gripper releases the handle to grasp the
#   object. Finally, the robot inserts the object at the center of the estimated bag
#   opening while the other gripper still holds the bag."
#
#   * HandleFling: both handle centres (Pin-Pull's points: the bag's ends when fewer than
#     two handles are seen), lift, 2 shakes, 3 flings; both grippers keep holding;
#   * HeldInsert, one object per action, each at the centre of the rim hull of a fresh
#     frame: the right gripper lets go of its handle (first time) and fetches the object;
#   * then the trial's lift: the left gripper, still holding the bag, is raised to the
#     lift height (its Pin-Pull is skipped while it holds; one that lost the bag pulls the
#     left handle again first).
#
# No opening check and no retry, as in the paper. docs/baselines.md.
version: 1

include: [../autobag.yaml]

tree:
  type: Sequence
  name: Handles
  memory: true
  children:
    - type: Selector
      name: Fling open and insert, or give up
      memory: true
      children:
        - type: Sequence
          name: Fling open and insert
          memory: true
          children:
            - type: HandleFling
              name: Grasp both handles, shake and fling
            - type: Repeat
              name: Insert the objects while the left gripper holds
              num_success: $objects
              child:
                type: HeldInsert
                name: Insert next object, holding
                count: $objects
                release_arm: right
        - type: GiveUp
          name: Go to lift
          reason: handles not grasped, or an object not inserted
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
          - type: Lift
            name: Lift
