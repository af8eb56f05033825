<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="ShakerDrive"
  guid="{6f1c2a4e-3b7d-4c1e-9a55-0d2f8e7b9c31}"
  description="Electrodynamic (voice-coil) shaker: armature mass on a suspension, driven by a coil from a sine amplifier whose amplitude a PI controller sets to hold the vibration amplitude; the load force comes in as an input"
  author="DemStepMonitor developers"
  version="0.1.0"
  license="MIT OR Apache-2.0"
  generationTool="hand-written"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="ShakerDrive"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false"/>

  <UnitDefinitions>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="N/A"><BaseUnit kg="1" m="1" s="-2" A="-1"/></Unit>
    <Unit name="Ohm"><BaseUnit kg="1" m="2" s="-3" A="-2"/></Unit>
    <Unit name="Hz"><BaseUnit s="-1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="V/m"><BaseUnit kg="1" m="1" s="-3" A="-1"/></Unit>
    <Unit name="V/(m.s)"><BaseUnit kg="1" m="1" s="-4" A="-1"/></Unit>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="A"><BaseUnit A="1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Initialization with the parameters used"/>
    <Category name="logStatusError" description="Calls that return fmi2Error: bad calls, bad parameter values, non-finite state"/>
    <Category name="logStatusFatal" description="Calls that return fmi2Fatal: a caught internal panic"/>
  </LogCategories>

  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.0001"/>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="mass" valueReference="1" causality="parameter" variability="fixed" initial="exact"
      description="Moving mass of the armature and table (the bed's own mass is in the DEM scene)">
      <Real start="0.03" unit="kg"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="stiffness" valueReference="2" causality="parameter" variability="fixed" initial="exact"
      description="Suspension stiffness; x is measured from the unloaded rest position, the armature's weight being carried by the suspension preload">
      <Real start="500.0" unit="N/m"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="damping" valueReference="3" causality="parameter" variability="fixed" initial="exact"
      description="Mechanical damping of the suspension">
      <Real start="0.4" unit="N.s/m"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="force_constant" valueReference="4" causality="parameter" variability="fixed" initial="exact"
      description="Coil force constant Bl (also the back-EMF constant, V.s/m)">
      <Real start="3.0" unit="N/A"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="resistance" valueReference="5" causality="parameter" variability="fixed" initial="exact"
      description="Coil resistance (the inductance is neglected)">
      <Real start="3.5" unit="Ohm"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="frequency" valueReference="6" causality="parameter" variability="fixed" initial="exact"
      description="Drive frequency of the amplifier's sine">
      <Real start="15.0" unit="Hz"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="amplitude_ref" valueReference="7" causality="parameter" variability="fixed" initial="exact"
      description="Vibration amplitude the controller holds">
      <Real start="0.002" unit="m"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="ramp_time" valueReference="8" causality="parameter" variability="fixed" initial="exact"
      description="The amplitude reference rises linearly from 0 to amplitude_ref over this time">
      <Real start="0.2" unit="s"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="kp" valueReference="9" causality="parameter" variability="fixed" initial="exact"
      description="Proportional gain of the amplitude controller">
      <Real start="200.0" unit="V/m"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="ki" valueReference="10" causality="parameter" variability="fixed" initial="exact"
      description="Integral gain of the amplitude controller">
      <Real start="4000.0" unit="V/(m.s)"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="tau_amplitude" valueReference="11" causality="parameter" variability="fixed" initial="exact"
      description="Time constant of each of the two cascaded low-pass filters of the synchronous amplitude demodulator">
      <Real start="0.03" unit="s"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="voltage_max" valueReference="12" causality="parameter" variability="fixed" initial="exact"
      description="Largest amplifier voltage amplitude">
      <Real start="5.0" unit="V"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="dt_max" valueReference="13" causality="parameter" variability="fixed" initial="exact"
      description="Largest internal Runge-Kutta step; each fmi2DoStep(h) takes the smallest number of equal steps not longer than this">
      <Real start="1e-05" unit="s"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="load_force" valueReference="100" causality="input" variability="continuous"
      description="Force the load exerts on the armature against its positive direction (connect the bed's wall_force)">
      <Real start="0.0" unit="N"/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="position" valueReference="200" causality="output" variability="continuous" initial="calculated"
      description="Armature displacement from its unloaded rest position">
      <Real unit="m"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="velocity" valueReference="201" causality="output" variability="continuous" initial="calculated"
      description="Armature velocity (connect to the bed's wall_velocity)">
      <Real unit="m/s"/></ScalarVariable>
    <!-- 17 --><ScalarVariable name="acceleration" valueReference="202" causality="output" variability="continuous" initial="calculated"
      description="Armature acceleration under the current load_force">
      <Real unit="m/s2"/></ScalarVariable>
    <!-- 18 --><ScalarVariable name="current" valueReference="203" causality="output" variability="continuous" initial="calculated"
      description="Coil current">
      <Real unit="A"/></ScalarVariable>
    <!-- 19 --><ScalarVariable name="voltage" valueReference="204" causality="output" variability="continuous" initial="calculated"
      description="Amplifier output voltage">
      <Real unit="V"/></ScalarVariable>
    <!-- 20 --><ScalarVariable name="coil_force" valueReference="205" causality="output" variability="continuous" initial="calculated"
      description="Electromagnetic force Bl i on the armature">
      <Real unit="N"/></ScalarVariable>
    <!-- 21 --><ScalarVariable name="amplitude" valueReference="206" causality="output" variability="continuous" initial="calculated"
      description="Vibration amplitude estimated by the synchronous demodulator">
      <Real unit="m"/></ScalarVariable>
    <!-- 22 --><ScalarVariable name="amplitude_reference" valueReference="207" causality="output" variability="continuous" initial="calculated"
      description="Current amplitude reference (ramped)">
      <Real unit="m"/></ScalarVariable>
    <!-- 23 --><ScalarVariable name="voltage_amplitude" valueReference="208" causality="output" variability="continuous" initial="calculated"
      description="Controller output: amplitude of the amplifier voltage">
      <Real unit="V"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies=""/>
      <Unknown index="17" dependencies="14"/>
      <Unknown index="18" dependencies=""/>
      <Unknown index="19" dependencies=""/>
      <Unknown index="20" dependencies=""/>
      <Unknown index="21" dependencies=""/>
      <Unknown index="22" dependencies=""/>
      <Unknown index="23" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
