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
        <geom name="right_thigh" size="0.05 0.176245" pos="0 0 -0.176245"/>
        <body name="right_leg" pos="0 0 -0.786363">
          <joint name="right_knee" range="-2.61799 0" pos="0 0 0.433874"/>
          <geom name="right_leg" size="0.04 0.433874"/>
          <body name="right_foot" pos="0.0685192 0 -0.433874">
            <joint name="right_ankle" range="-0.785398 0.785398" pos="-0.0685192 0 0"/>
            <geom name="right_foot" size="0.05 0.114199" quat="0.707107 0 0.707107 0"/>
          </body>
        </body>
      </body>
      <body name="left_thigh" pos="0 0.05 -0.3">
        <joint name="left_hip" range="-0.349066 1.74533"/>
        <geom name="left_thigh" size="0.05 0.301475" pos="0 0 -0.301475"/>
        <body name="left_leg" pos="0 0 -0.750417">
          <joint name="left_knee" range="-2.61799 0" pos="0 0 0.147468"/>
          <geom name="left_leg" size="0.04 0.147468"/>
          <body name="left_foot" pos="0.0394394 0 -0.147468">
            <joint name="left_ankle" range="-0.785398 0.785398" pos="-0.0394394 0 0"/>
            <geom name="left_foot" size="0.05 0.0657323" quat="0.707107 0 0.707107 0"/>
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
    <key name="start" qpos="0 1.77024 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
