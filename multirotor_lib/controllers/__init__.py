"""Controllers behind one calling convention (see multirotor_lib.sim.simulation)."""
