<!-- A Cartesian RKorr Ethernet config laid out as KUKA's RSI example is (written from the RSI
     protocol notes, docs: README "Which KUKA RSI setups rthshil speaks"): every runtime group in
     SEND, the technology parameters DEF_Tech.C1 in SEND and DEF_Tech.T2 in RECEIVE, user
     channels beside RKorr. -->
<ROOT>
  <CONFIG>
    <IP_NUMBER>192.168.1.10</IP_NUMBER>
    <PORT>49152</PORT>
    <SENTYPE>ImFree</SENTYPE>
    <ONLYSEND>FALSE</ONLYSEND>
  </CONFIG>
  <SEND>
    <ELEMENTS>
      <ELEMENT TAG="DEF_RIst" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_RSol" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_AIPos" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_ASPos" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_EIPos" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_ESPos" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_MACur" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_MECur" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_Delay" TYPE="LONG" INDX="INTERNAL" />
      <ELEMENT TAG="DEF_Tech.C1" TYPE="DOUBLE" INDX="INTERNAL" />
      <ELEMENT TAG="DiL" TYPE="LONG" INDX="1" />
      <ELEMENT TAG="Digout.o1" TYPE="BOOL" INDX="2" />
      <ELEMENT TAG="Digout.o2" TYPE="BOOL" INDX="3" />
      <ELEMENT TAG="Digout.o3" TYPE="BOOL" INDX="4" />
      <ELEMENT TAG="Source1" TYPE="DOUBLE" INDX="5" />
      <ELEMENT TAG="OvPro.R" TYPE="DOUBLE" INDX="6" />
    </ELEMENTS>
  </SEND>
  <RECEIVE>
    <ELEMENTS>
      <ELEMENT TAG="DEF_EStr" TYPE="STRING" INDX="INTERNAL" />
      <ELEMENT TAG="RKorr.X" TYPE="DOUBLE" INDX="1" HOLDON="1" />
      <ELEMENT TAG="RKorr.Y" TYPE="DOUBLE" INDX="2" HOLDON="1" />
      <ELEMENT TAG="RKorr.Z" TYPE="DOUBLE" INDX="3" HOLDON="1" />
      <ELEMENT TAG="RKorr.A" TYPE="DOUBLE" INDX="4" HOLDON="1" />
      <ELEMENT TAG="RKorr.B" TYPE="DOUBLE" INDX="5" HOLDON="1" />
      <ELEMENT TAG="RKorr.C" TYPE="DOUBLE" INDX="6" HOLDON="1" />
      <ELEMENT TAG="DiO" TYPE="LONG" INDX="7" HOLDON="1" />
      <ELEMENT TAG="FREE" TYPE="DOUBLE" INDX="8" HOLDON="1" />
      <ELEMENT TAG="DEF_Tech.T2" TYPE="DOUBLE" INDX="INTERNAL" HOLDON="1" />
      <ELEMENT TAG="Stop" TYPE="BOOL" INDX="9" HOLDON="1" />
    </ELEMENTS>
  </RECEIVE>
</ROOT>
