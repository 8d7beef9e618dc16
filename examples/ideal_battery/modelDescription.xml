<?xml version="1.0" encoding="UTF-8"?>
<!-- A user's own battery for the quadcopter system: a compiled C FMU (no Python inside), with
     the connectors of the project's Battery FMU so that it drops into ssp/quadcopter.ssd.
     See README.md in this folder. -->
<fmiModelDescription fmiVersion="2.0" modelName="IdealBattery"
    guid="{6c1f5a0e-3b7d-4e57-9a55-2f8c0d4b1e93}"
    description="Ideal battery: constant EMF behind a series resistance, coulomb-counted charge"
    generationTool="quadsim examples/ideal_battery (hand-written)"
    author="quadsim contributors" license="BSD-3-Clause" version="1.0"
    variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="IdealBattery" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUstate="true" canSerializeFMUstate="false"
      canNotUseMemoryManagementFunctions="true" canBeInstantiatedOnlyOncePerProcess="false"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="A"><BaseUnit A="1"/></Unit>
    <Unit name="A.h"><BaseUnit A="1" s="1" factor="3600"/></Unit>
    <Unit name="A.s"><BaseUnit A="1" s="1"/></Unit>
    <Unit name="Ohm"><BaseUnit kg="1" m="2" s="-3" A="-2"/></Unit>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Refused inputs and exceeded limits"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="E" valueReference="0" causality="parameter"
        variability="fixed" description="electromotive force"><Real unit="V" start="11.1"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="R" valueReference="1" causality="parameter"
        variability="fixed" description="series resistance"><Real unit="Ohm" start="0.01" min="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="capacity" valueReference="2" causality="parameter"
        variability="fixed" description="charge when full"><Real unit="A.h" start="1.3" min="0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="i_max" valueReference="3" causality="parameter"
        variability="fixed" description="largest total current; more is an error"><Real unit="A" start="1000" min="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="current_1" valueReference="4" causality="input"
        variability="continuous" description="current drawn by motor 1"><Real unit="A" start="0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="current_2" valueReference="5" causality="input"
        variability="continuous" description="current drawn by motor 2"><Real unit="A" start="0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="current_3" valueReference="6" causality="input"
        variability="continuous" description="current drawn by motor 3"><Real unit="A" start="0"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="current_4" valueReference="7" causality="input"
        variability="continuous" description="current drawn by motor 4"><Real unit="A" start="0"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="v_batt" valueReference="8" causality="output"
        variability="continuous" initial="calculated" description="terminal voltage E - R*i_total"><Real unit="V"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="i_avail" valueReference="9" causality="output"
        variability="continuous" initial="calculated" description="current available to each motor, i_max/4"><Real unit="A"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="soc" valueReference="10" causality="output"
        variability="continuous" initial="calculated" description="state of charge"><Real unit="1"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="i_total" valueReference="11" causality="output"
        variability="continuous" initial="calculated" description="sum of the four currents"><Real unit="A"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="i_mean" valueReference="12" causality="output"
        variability="continuous" initial="calculated" description="mean current since the start"><Real unit="A"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="remaining" valueReference="13" causality="output"
        variability="continuous" initial="calculated" description="charge left"><Real unit="A.s"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="9" dependencies="5 6 7 8"/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies="5 6 7 8"/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="9" dependencies="1 2 5 6 7 8"/>
      <Unknown index="10" dependencies="4"/>
      <Unknown index="11" dependencies="3"/>
      <Unknown index="12" dependencies="5 6 7 8"/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies="3"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
