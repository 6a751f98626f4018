"""File I/O: OpenSim tables (`sto`), EMG (`emg`), ground reaction forces (`grf`) and the OpenSim
trial importer (`physinv.io.opensim`, which runs OpenSim in its own process)."""
from physinv.io.sto import PhysinvDataWarning, Table, read_table, to_radians, write_table

__all__ = ["PhysinvDataWarning", "Table", "read_table", "write_table", "to_radians"]
