"""octobench: a multi-agent RL benchmark on the hierarchical foraging CyberOctopus."""

__version__ = "0.1.0"
