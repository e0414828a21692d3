<?xml version="1.0" encoding="utf-8"?>
<!-- rthshil signal flow for RSI 3 (KSS 8.2, 8.3), ports 1-based (the .rsi.xml beside .rsi and .rsi.diagram).
     Recreate it in RSIVisual/WorkVisual with these objects, parameters and links if the
     import does not take this file; `rthshil doctor` reads it to check the wiring.
     On the controller: C:\KRC\ROBOTER\Config\User\Common\SensorInterface\RTHS_RSI.rsi.xml (with RTHS_RSI.rsi and RTHS_RSI.rsi.diagram from RSIVisual) -->
<RSIObjects Version="3" Indexing="1">
  <Object Type="ETHERNET" Name="ETHERNET1">
    <Parameter Name="ConfigFile" Value="RTHS_RSI_ETHERNET.xml"/>
    <Parameter Name="Timeout" Value="100"/>
    <Parameter Name="Flag" Value="1"/>
    <Parameter Name="Precision" Value="4"/>
  </Object>
  <Object Type="POSCORR" Name="POSCORR1">
    <Parameter Name="RefCorrSys" Value="Base"/>
    <Parameter Name="LowerLimX" Value="-5"/>
    <Parameter Name="LowerLimY" Value="-5"/>
    <Parameter Name="LowerLimZ" Value="-50"/>
    <Parameter Name="UpperLimX" Value="5"/>
    <Parameter Name="UpperLimY" Value="5"/>
    <Parameter Name="UpperLimZ" Value="50"/>
    <Parameter Name="MaxRotAngle" Value="1"/>
  </Object>
  <Object Type="POSCORRMON" Name="POSCORRMON1">
    <Parameter Name="MaxTrans" Value="60"/>
    <Parameter Name="MaxRotAngle" Value="2"/>
  </Object>
  <Object Type="STOP" Name="STOP1"/>
  <!-- RECEIVE INDX (1-based in the Ethernet config) n is ETHERNET1 output n here -->
  <Link From="ETHERNET1" FromPort="1" To="POSCORR1" ToPort="CorrX"/>
  <Link From="ETHERNET1" FromPort="2" To="POSCORR1" ToPort="CorrY"/>
  <Link From="ETHERNET1" FromPort="3" To="POSCORR1" ToPort="CorrZ"/>
  <Link From="ETHERNET1" FromPort="7" To="STOP1" ToPort="In"/>
  <Link From="POSCORR1" FromPort="Out" To="POSCORRMON1" ToPort="In"/>
</RSIObjects>
