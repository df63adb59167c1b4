"""suturecli: plan, simulate and execute autonomous RCM suturing with a TM5-700 + EndoWrist."""

__version__ = "0.1.0"
