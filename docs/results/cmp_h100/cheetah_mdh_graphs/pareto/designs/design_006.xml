<mujoco model="cheetah">
  <compiler angle="radian"/>

  <option timestep="0.01" iterations="4" ls_iterations="8">
    <flag eulerdamp="disable"/>
  </option>

  <size nkey="1"/>

  <default>
    <joint stiffness="8" armature="0.1" damping="0.01" axis="0 1 0" limited="true"/>
    <geom friction="0.4 0.1 0.1"/>
    <general ctrlrange="-1 1" ctrllimited="true"/>
  </default>

  <worldbody>
    <geom name="floor" size="100 0.8 0.5" pos="98 0 0" type="plane" density="660.885"/>
    <light name="light" pos="0 0 3"/>
    <body name="torso" pos="0 0 0.7">
      <joint name="rootx" type="slide" stiffness="0" armature="0" damping="0" axis="1 0 0" limited="false"/>
      <joint name="rootz" type="slide" stiffness="0" armature="0" damping="0" axis="0 0 1" limited="false"/>
      <joint name="rooty" stiffness="0" armature="0" damping="0" limited="false"/>
      <geom name="torso" size="0.046 0.5" quat="0.707107 0 -0.707107 0" type="capsule" density="660.885"/>
      <geom name="head" size="0.046 0.15" pos="0.6 0 0.1" quat="0.906308 0 0.422618 0" type="capsule" density="660.885"/>
      <camera name="side" quat="0.707107 0.707107 0 0" pos="0 -3 0" mode="trackcom"/>
      <body name="bthigh" pos="-0.5 0 0">
        <joint name="bthigh" stiffness="240" range="-0.523599 1.0472" damping="6"/>
        <geom name="bthigh" size="0.046 0.223781" pos="0.154332 0 -0.200632" quat="-0.325568 0 -0.945519 0" type="capsule" density="660.885"/>
        <body name="bshin" pos="0.246931 0 -0.38583">
          <joint name="bshin" stiffness="180" range="-0.872665 0.872665" damping="4.5"/>
          <geom name="bshin" size="0.046 0.183433" pos="-0.171204 0 -0.0856021" quat="0.529919 0 -0.848048 0" type="capsule" density="660.885"/>
          <body name="bfoot" pos="-0.342409 0 -0.171204">
            <joint name="bfoot" stiffness="120" range="-4.01426 0.872665" damping="3"/>
            <geom name="bfoot" size="0.046 0.0770407" pos="0.0245875 0 -0.0794995" quat="0.991445 0 -0.130526 0" type="capsule" density="660.885"/>
          </body>
        </body>
      </body>
      <body name="fthigh" pos="0.5 0 0">
        <joint name="fthigh" stiffness="180" range="-0.994838 0.00698132" damping="4.5"/>
        <geom name="fthigh" size="0.046 0.251812" pos="-0.132533 0 -0.227199" quat="0.965926 0 0.258819 0" type="capsule" density="660.885"/>
        <body name="fshin" pos="-0.265065 0 -0.454398">
          <joint name="fshin" stiffness="120" range="-1.22173 0.872665" damping="3"/>
          <geom name="fshin" size="0.046 0.109994" pos="0.0674492 0 -0.0933911" quat="0.956305 0 -0.292372 0" type="capsule" density="660.885"/>
          <body name="ffoot" pos="0.134898 0 -0.186782">
            <joint name="ffoot" stiffness="60" range="-0.488692 0.488692" damping="1.5"/>
            <geom name="ffoot" size="0.046 0.066919" pos="0.0430194 0 -0.066919" quat="0.956305 0 -0.292372 0" type="capsule" density="660.885"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="bthigh" joint="bthigh" gear="120"/>
    <general name="bshin" joint="bshin" gear="90"/>
    <general name="bfoot" joint="bfoot" gear="60"/>
    <general name="fthigh" joint="fthigh" gear="90"/>
    <general name="fshin" joint="fshin" gear="60"/>
    <general name="ffoot" joint="ffoot" gear="30"/>
  </actuator>

  <keyframe>
    <key name="start" qpos="0 0.18578 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
