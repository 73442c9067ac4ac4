"""The real-time policy runtime through its C API (include/aorl/rt/aorl_rt.h): numpy float32 in, float32 out.

    policy = aorl.rt.Policy("runs/vib/policy/policy.aorlrt")
    command = policy.step(observation, previous_command)   # one frame, allocation-free in C
"""

from ._aorl import rt as _rt

Policy = _rt.Policy
instruction_set = _rt.instruction_set
FORMAT_VERSION = _rt.FORMAT_VERSION

__all__ = ["Policy", "instruction_set", "FORMAT_VERSION"]
