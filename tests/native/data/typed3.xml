<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Typed" instantiationToken="{5d1c2a3e-0000-4000-8000-000000000003}">
  <CoSimulation modelIdentifier="Typed" canHandleVariableCommunicationStepSize="true"/>
  <TypeDefinitions>
    <EnumerationType name="Level"><Item name="low" value="1"/><Item name="high" value="2"/></EnumerationType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="gain" valueReference="1" causality="parameter" variability="fixed" start="2"/>
    <Float64 name="x" valueReference="2" causality="input" start="0"/>
    <Float64 name="y" valueReference="3" causality="output"/>
    <Int32 name="k" valueReference="4" causality="input" variability="discrete" start="0"/>
    <Int32 name="k_out" valueReference="5" causality="output" variability="discrete"/>
    <Boolean name="b" valueReference="6" causality="input" variability="discrete" start="false"/>
    <Boolean name="b_out" valueReference="7" causality="output" variability="discrete"/>
    <Enumeration name="e" valueReference="8" declaredType="Level" causality="input" variability="discrete" start="1"/>
    <Enumeration name="e_out" valueReference="9" declaredType="Level" causality="output" variability="discrete"/>
    <String name="s" valueReference="10" causality="input" variability="discrete"><Start value="a"/></String>
    <String name="s_out" valueReference="11" causality="output" variability="discrete"/>
    <Float32 name="f" valueReference="12" causality="input" start="0.5"/>
    <Float32 name="f_out" valueReference="13" causality="output"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3"/><Output valueReference="5"/><Output valueReference="7"/>
    <Output valueReference="9"/><Output valueReference="11"/><Output valueReference="13"/>
  </ModelStructure>
</fmiModelDescription>
