<!-- The wheelchair on a plain floor (menagerie style: the robot file holds no floor). -->
<mujoco model="wheelchair scene">
  <include file="wheelchair.xml"/>

  <statistic center="0.2 0 0.5" extent="2"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="140" elevation="-25"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 3.5" dir="0 0 -1" directional="true"/>
    <!-- indoor floor: priority 1 so its friction (and condim 6) decides the wheel contacts -->
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" group="1"
          condim="6" friction="0.9 0.02 0.002" priority="1"/>
  </worldbody>
</mujoco>
