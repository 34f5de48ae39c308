<?xml version="1.0" encoding="UTF-8"?>
<!-- The stand's SROS2 policy (docs/security.md): who may publish and subscribe which topic.
     Beside the topic table (msgs/src/topics.rs): tests/security_policy.rs fails if the two disagree.
     `flystand security generate-artifacts KEYSTORE` signs one permissions document per enclave. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/fly/fly_drive">
      <profiles>
        <profile ns="/fly" node="fly_drive">
          <topics publish="ALLOW">
            <topic>drive/samples</topic>
            <topic>drive/state</topic>
            <topic>/clock</topic>
            <topic>stand/progress</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>drive/command</topic>
            <topic>stand/progress</topic>
            <topic>/clock</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/fly/fly_plant">
      <profiles>
        <profile ns="/fly" node="fly_plant">
          <topics publish="ALLOW">
            <topic>wing_angle</topic>
            <topic>wing_forces</topic>
            <topic>stand/progress</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>drive/samples</topic>
            <topic>stand/progress</topic>
            <topic>/clock</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/fly/fly_torque_sensor">
      <profiles>
        <profile ns="/fly" node="fly_torque_sensor">
          <topics publish="ALLOW">
            <topic>body_torque</topic>
            <topic>torque_sensor/status</topic>
            <topic>stand/progress</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>wing_forces</topic>
            <topic>torque_sensor/tare</topic>
            <topic>stand/progress</topic>
            <topic>/clock</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/fly/fly_estimator">
      <profiles>
        <profile ns="/fly" node="fly_estimator">
          <topics publish="ALLOW">
            <topic>stroke</topic>
            <topic>stand/progress</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>wing_angle</topic>
            <topic>body_torque</topic>
            <topic>drive/samples</topic>
            <topic>stand/progress</topic>
            <topic>/clock</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/fly/fly_controller">
      <profiles>
        <profile ns="/fly" node="fly_controller">
          <topics publish="ALLOW">
            <topic>drive/command</topic>
            <topic>controller/status</topic>
            <topic>stand/progress</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>torque_setpoint</topic>
            <topic>actuator_setpoint</topic>
            <topic>stroke</topic>
            <topic>drive/state</topic>
            <topic>stand/progress</topic>
            <topic>/clock</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/fly/fly_state_publisher">
      <profiles>
        <profile ns="/fly" node="fly_state_publisher">
          <topics publish="ALLOW">
            <topic>/tf</topic>
            <topic>/tf_static</topic>
            <topic>/robot_description</topic>
            <topic>stand/progress</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>wing_angle</topic>
            <topic>stand/progress</topic>
            <topic>/clock</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/fly/fly_recorder">
      <profiles>
        <profile ns="/fly" node="fly_recorder">
          <topics publish="ALLOW">
            <topic>stand/progress</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/*</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- /fly/experiment: the experiment runner (`flystand experiment`): the plan's setpoints, tares and marks; it reads the whole stand -->
    <enclave path="/fly/experiment">
      <profiles>
        <profile ns="/fly" node="experiment">
          <topics publish="ALLOW">
            <topic>torque_setpoint</topic>
            <topic>actuator_setpoint</topic>
            <topic>torque_sensor/tare</topic>
            <topic>experiment/event</topic>
            <topic>stand/progress</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/*</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- /fly/operator: the operator's tools (`flystand topic|param|node|bag`, an independent ROS 2 client): may command the stand and read everything -->
    <enclave path="/fly/operator">
      <profiles>
        <profile ns="/fly" node="operator">
          <topics publish="ALLOW">
            <topic>torque_setpoint</topic>
            <topic>actuator_setpoint</topic>
            <topic>drive/command</topic>
            <topic>torque_sensor/tare</topic>
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/*</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- /fly/view: the Foxglove bridge (`flystand view`): reads everything, commands nothing (a view that may publish runs as /fly/operator) -->
    <enclave path="/fly/view">
      <profiles>
        <profile ns="/fly" node="view">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/*</topic>
          </topics>
          <services reply="ALLOW" request="ALLOW">
            <service>/*</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
