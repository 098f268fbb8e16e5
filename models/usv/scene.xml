<mujoco model="otter_usv scene">
  <include file="usv.xml"/>
  <statistic center="0 0 0" extent="4"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>
  <worldbody>
    <light pos="0 0 10" dir="0 0 -1" directional="true"/>
    <geom name="seabed" size="0 0 0.05" pos="0 0 -20" type="plane" rgba="0.35 0.3 0.22 1"/>
  </worldbody>
  <keyframe>
    <key name="afloat" qpos="0 0 0 1 0 0 0"/>
  </keyframe>
</mujoco>
