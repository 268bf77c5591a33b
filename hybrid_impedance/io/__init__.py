"""The edge where files meet the schema: YAML configs in, run folders out.

:mod:`~hybrid_impedance.io.yaml` reads YAML (duplicate keys refused),
:mod:`~hybrid_impedance.io.config` validates a config file into the schema
(:mod:`hybrid_impedance.spec`) and dumps it back, and
:mod:`~hybrid_impedance.io.run_folder` writes a run folder atomically.
"""
