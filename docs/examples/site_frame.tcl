# A two-storey shear frame in OpenSees (Tcl) whose first storey is tested by `rthshil site`:
# the same frame as site_frame.py (SI units: m, N, kg, s). Start the site first, then
#     OpenSees site_frame.tcl
# Set storey1 to "elastic" or "steel01" for the all-numerical frame a hybrid run is compared with.
set storey1 generic
set port 8090
set dt 0.01
set duration 3.0
set scale 0.2
set mass 100.0
set k1 2.0e4
set k2 2.0e4
set fy 60.0
set b 0.1
set zeta 0.02

wipe
model basic -ndm 1 -ndf 1
node 1 0.0
node 2 0.0
node 3 0.0
fix 1 1
mass 2 $mass
mass 3 $mass
uniaxialMaterial Elastic 2 $k2
if {$storey1 == "generic"} {
    # the tested storey: its two nodes' DOF 1, the site on this computer
    element genericClient 1 -node 1 2 -dof 1 -dof 1 -server $port 127.0.0.1 -noRayleigh
} elseif {$storey1 == "elastic"} {
    uniaxialMaterial Elastic 1 $k1
    element zeroLength 1 1 2 -mat 1 -dir 1
} else {
    uniaxialMaterial Steel01 1 $fy $k1 $b
    element zeroLength 1 1 2 -mat 1 -dir 1
}
element zeroLength 2 2 3 -mat 2 -dir 1
set omega1 [expr {0.618 * sqrt(0.5 * ($k1 + $k2) / $mass)}]
rayleigh [expr {2.0 * $zeta * $omega1}] 0.0 0.0 0.0
# elcentro.csv: rthshil/model/groundmotions, resampled at dt from its first non-zero sample
# (python docs/examples/site_frame.py --write-record elcentro_dt.txt writes this file)
timeSeries Path 1 -dt $dt -filePath elcentro_dt.txt -factor $scale
pattern UniformExcitation 1 1 -accel 1
constraints Plain
numberer Plain
system BandGeneral
integrator AlphaOS 1.0
algorithm Linear
analysis Transient
recorder Node -file floors.out -time -node 2 3 -dof 1 disp
set steps [expr {int($duration / $dt)}]
for {set i 0} {$i < $steps} {incr i} {
    if {[analyze 1 $dt] != 0} { puts "step $i failed"; break }
}
wipe
