"""Live views of a run (``openral run ... --foxglove``). Observers only: nothing here
publishes on the bus or changes what the run computes."""
