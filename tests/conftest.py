import os

# Tests run on the CPU with two host devices, so sharding paths are exercised too.
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
os.environ.setdefault("JAX_PLATFORMS", "cpu")
