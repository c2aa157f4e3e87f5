"""From files to a Model: the machine file (linkage, netlist, pumps, motor), the duty cycle, the
initial state and which declaration governs each key of a machine file.
"""
