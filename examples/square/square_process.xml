<?xml version='1.0' encoding='UTF-8'?>
<Process name="Milling" type="Edge">
  <Parameter name="SpindleSpeed" unit="1/min" default="1000"/>
  <Parameter name="FeedRate" unit="mm/min" default="300"/>
  <Parameter name="DeepCut" unit="mm" default="1"/>
  <Parameter name="NrToolTeeth" default="4"/>
  <ProcessFrameConstraints>
    <GeoParameter name="X_FrameConstraint" unit="mm" type="Fixed" value="0.0"/>
    <GeoParameter name="Y_FrameConstraint" unit="mm" type="Fixed" value="0.0"/>
    <GeoParameter name="Z_FrameConstraint" unit="mm" type="Fixed" value="0.0"/>
    <GeoParameter name="A_FrameConstraint" unit="degree" type="Range" min="-180.0" max="180.0" value="0.0"/>
    <GeoParameter name="B_FrameConstraint" unit="degree" type="Fixed" value="0.0"/>
    <GeoParameter name="C_FrameConstraint" unit="degree" type="Fixed" value="0.0"/>
  </ProcessFrameConstraints>
</Process>
