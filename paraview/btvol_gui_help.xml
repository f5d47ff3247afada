<?xml version="1.0" ?>
<!-- Qt test playback, given to paraview as its test script by scripts/paraview-gui.sh:
     presses the Properties panel's "?", which opens the help page of the active proxy. -->
<pqevents>
  <pqevent object="pqClientMainWindow/propertiesDock/propertiesPanel/Help" command="activate" arguments="" />
</pqevents>
