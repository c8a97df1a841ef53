<?xml version="1.0" encoding="utf-8"?>
<!-- The ship rolling in waves with the sloshing tank in OSP libcosim (docs/COUPLING.md).
     The FMUs are the ones `slosh fmu build-ship` and `slosh fmu build` write to target/fmu/.
     The ship's fluid.* parameters (the tank's frozen fluid, moved to the ship's left-hand
     side) are set by fmi/ship_roll_osp.py from the tank FMU's outputs of the same names;
     the values below are those of the default tank (0.6 x 0.06 m of water, 1 m breadth, roll
     axis at the bottom centre). -->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>0.01</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="ship" source="../../target/fmu/ship_roll.fmu">
      <InitialValues>
        <InitialValue variable="wave.moment"><Real value="20"/></InitialValue>
        <InitialValue variable="wave.period"><Real value="1.6"/></InitialValue>
        <InitialValue variable="wave.ramp"><Real value="3.2"/></InitialValue>
        <InitialValue variable="fluid.mass"><Real value="36"/></InitialValue>
        <InitialValue variable="fluid.cgX"><Real value="0"/></InitialValue>
        <InitialValue variable="fluid.cgY"><Real value="0.03"/></InitialValue>
        <InitialValue variable="fluid.inertia"><Real value="1.1232"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="tank" source="../../target/fmu/slosh.fmu">
      <InitialValues>
        <InitialValue variable="l0"><Real value="0.01"/></InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
  <Connections>
    <VariableConnection>
      <Variable simulator="ship" name="tank.x"/>
      <Variable simulator="tank" name="tank.x"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="ship" name="tank.y"/>
      <Variable simulator="tank" name="tank.y"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="ship" name="tank.theta"/>
      <Variable simulator="tank" name="tank.theta"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="ship" name="tank.vx"/>
      <Variable simulator="tank" name="tank.vx"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="ship" name="tank.vy"/>
      <Variable simulator="tank" name="tank.vy"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="ship" name="tank.omega"/>
      <Variable simulator="tank" name="tank.omega"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="ship" name="tank.ax"/>
      <Variable simulator="tank" name="tank.ax"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="ship" name="tank.ay"/>
      <Variable simulator="tank" name="tank.ay"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="ship" name="tank.alpha"/>
      <Variable simulator="tank" name="tank.alpha"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="tank" name="moment.z.mean"/>
      <Variable simulator="ship" name="tank.moment"/>
    </VariableConnection>
  </Connections>
</OspSystemStructure>
