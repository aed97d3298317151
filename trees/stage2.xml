<?xml version="1.0"?>
<!-- AutoBag Stage 2 (enlarge the opening until it is large and round) in BehaviorTree.CPP
     format, for users of BT.CPP / Groot2. The same leaf classes as the YAML trees, loaded by
     py_trees' own XML parser: autobag-bt validate / dot / run accept .xml files. -->
<root BTCPP_format="4" main_tree_to_execute="Stage2">
  <BehaviorTree ID="Stage2">
    <Retry name="Stage 2 loop" num_failures="15">
      <Fallback name="Stage 2">
        <OpeningReady name="Opening ready?" min_hull_area="0.45" max_elongation="2.88"/>
        <SuccessIsFailure name="Enlarge, then re-check">
          <Sequence name="Enlarge opening">
            <RecentreGuard name="Guard rotate">
              <Rotate name="Align minor axis" mode="align_minor_axis"/>
            </RecentreGuard>
            <!-- Rotate alone can leave the opening ready: look again before dilating, before
                 any recentring (a Recenter can close it) and after it. -->
            <Fallback name="Dilate unless ready">
              <OpeningReady name="Ready after rotate?" min_hull_area="0.45" max_elongation="2.88"/>
              <RecentreGuard name="Guard dilate">
                <Fallback name="Dilate unless recentring left it ready">
                  <OpeningReady name="Ready after recentring?" min_hull_area="0.45" max_elongation="2.88"/>
                  <Dilate name="Dilate"/>
                </Fallback>
              </RecentreGuard>
            </Fallback>
          </Sequence>
        </SuccessIsFailure>
      </Fallback>
    </Retry>
  </BehaviorTree>
</root>
