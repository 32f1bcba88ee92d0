<mujoco model="walker">
  <compiler angle="radian"/>

  <option timestep="0.005" iterations="2" ls_iterations="5">
    <flag eulerdamp="disable"/>
  </option>

  <size nkey="1"/>

  <default>
    <joint solimplimit="0 0.99 0.01" armature="0.01" damping="0.1" axis="0 -1 0" limited="true"/>
    <geom type="capsule" contype="0" conaffinity="0" friction="0.7 0.1 0.1"/>
    <general ctrllimited="false"/>
  </default>

  <worldbody>
    <geom name="floor" size="250 0.8 0.2" pos="248 0 0" type="plane" contype="1" conaffinity="1"/>
    <light name="light" pos="0 0 3"/>
    <body name="torso">
      <joint name="rootx" type="slide" armature="0" damping="0" axis="1 0 0" limited="false"/>
      <joint name="rootz" type="slide" armature="0" damping="0" axis="0 0 1" limited="false"/>
      <joint name="rooty" armature="0" damping="0" axis="0 1 0" limited="false"/>
      <geom name="torso" size="0.07 0.3"/>
      <camera name="side" quat="0.707107 0.707107 0 0" pos="0 -3 0" mode="trackcom"/>
      <body name="right_thigh" pos="0 -0.05 -0.3">
        <joint name="right_hip" range="-0.349066 1.74533"/>
        <geom name="right_thigh" size="0.05 0.176185" pos="0 0 -0.176185"/>
        <body name="right_leg" pos="0 0 -0.762937">
          <joint name="right_knee" range="-2.61799 0" pos="0 0 0.410566"/>
          <geom name="right_leg" size="0.04 0.410566"/>
          <body name="right_foot" pos="0.0615079 0 -0.410566">
            <joint name="right_ankle" range="-0.785398 0.785398" pos="-0.0615079 0 0"/>
            <geom name="right_foot" size="0.05 0.102513" quat="0.707107 0 0.707107 0"/>
          </body>
        </body>
      </body>
      <body name="left_thigh" pos="0 0.05 -0.3">
        <joint name="left_hip" range="-0.349066 1.74533"/>
        <geom name="left_thigh" size="0.05 0.29024" pos="0 0 -0.29024"/>
        <body name="left_leg" pos="0 0 -0.731336">
          <joint name="left_knee" range="-2.61799 0" pos="0 0 0.150856"/>
          <geom name="left_leg" size="0.04 0.150856"/>
          <body name="left_foot" pos="0.0405121 0 -0.150856">
            <joint name="left_ankle" range="-0.785398 0.785398" pos="-0.0405121 0 0"/>
            <geom name="left_foot" size="0.05 0.0675201" quat="0.707107 0 0.707107 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <pair geom1="floor" geom2="right_foot" name="right_foot_floor" friction="0.7 0.7"/>
    <pair geom1="floor" geom2="left_foot" name="left_foot_floor" friction="0.7 0.7"/>
  </contact>

  <actuator>
    <general name="right_thigh" joint="right_hip" gear="100"/>
    <general name="right_leg" joint="right_knee" gear="50"/>
    <general name="right_foot" joint="right_ankle" gear="20"/>
    <general name="left_thigh" joint="left_hip" gear="100"/>
    <general name="left_leg" joint="left_knee" gear="50"/>
    <general name="left_foot" joint="left_ankle" gear="20"/>
  </actuator>

  <keyframe>
    <key name="start" qpos="0 1.7235 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
