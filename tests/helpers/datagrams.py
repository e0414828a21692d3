"""<Rob> datagrams as a KR C4, a simulator and a minimal peer send them, and hostile ones."""

CONTROLLER = ('<Rob Type="KUKA">\r\n<RIst X="1768.00000" Y="0.00000" Z="{z:.5f}" A="0.00000" B="90.00000" C="0.00000"/>\r\n'
              '<RSol X="1768.00000" Y="0.00000" Z="640.00000" A="0.00000" B="90.00000" C="0.00000"/>\r\n'
              '<AIPos A1="0.0" A2="-90.0" A3="90.0" A4="0.0" A5="0.0" A6="0.0"/>\r\n<Delay D="0"/>\r\n'
              '<Digout o1="1.00" o2="0.00"/><DiL>0</DiL>\r\n<IPOC>{ipoc}</IPOC>\r\n</Rob>\r\n')
SIMULATOR = ('<Rob TYPE="KUKA"><RIst X="1768.0" Y="0.0" Z="{z}" A="0.0" B="90.0" C="0.0"/>'
             '<RSol X="1768.0" Y="0.0" Z="640.0" A="0.0" B="90.0" C="0.0"/><IPOC>{ipoc}</IPOC></Rob>')
MINIMAL = '<Rob Type="KUKA"><IPOC>{ipoc}</IPOC></Rob>'
HOSTILE = [
    b"\x00\xff garbage",
    b'<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;">]><Rob>&lol2;</Rob>',
    b'<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><Rob><IPOC>&x;</IPOC></Rob>',
    b"<Rob Type='KUKA'><RIst X='nan' Y='0' Z='0' A='0' B='0' C='0'/><IPOC>5</IPOC></Rob>",
    b"<Rob Type='KUKA'><RIst X='1e999' Y='0' Z='0' A='0' B='0' C='0'/><IPOC>5</IPOC></Rob>",
    b"<Rob" + b" " * 9000 + b"/>",
    b"<Rob Type='KUKA'><IPOC>-3</IPOC></Rob>",
    b"<Rob><RIst X='1'",
    b"<Sen Type='ImFree'><IPOC>5</IPOC></Sen>",
    b"<Rob></Rob>",
]
