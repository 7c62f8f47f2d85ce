"""Which CPU this is, as the reference manifests record it (tests/mitsuba, tests/opengl).

Mitsuba's LLVM back end (Dr.Jit) and Mesa's llvmpipe compile their kernels for the CPU they run
on, so a reference image is a function of that CPU's instruction set as well as of the scene:
vector width, FMA contraction and the approximate reciprocal square root (rsqrtps vs rsqrt14)
differ between an AVX2 and an AVX-512 machine. The manifests therefore record the CPU that made
each reference, and the checks compare a fresh render with a committed one strictly only when
both came from the same kind of CPU.
"""

import platform

# The flags that change the code an LLVM JIT emits for float kernels (in order of width).
ISA_FLAGS = ('sse4_2', 'avx', 'fma', 'avx2', 'avx512f', 'avx512dq', 'avx512bw', 'avx512vl')


def identity(cpuinfo_path='/proc/cpuinfo'):
    """{'vendor', 'model', 'isa', 'flags'} of this machine's first CPU; isa is the widest of
    avx512 / avx2 / sse (the vector width an LLVM JIT targets), flags the ISA_FLAGS present."""
    fields = {}
    try:
        with open(cpuinfo_path) as f:
            for line in f:
                if not line.strip():
                    break  # the first processor's block is enough
                key, _, value = line.partition(':')
                fields[key.strip()] = value.strip()
    except OSError:
        pass
    present = set(fields.get('flags', '').split())
    flags = [f for f in ISA_FLAGS if f in present]
    isa = 'avx512' if 'avx512f' in present else 'avx2' if 'avx2' in present else 'sse'
    return {'vendor': fields.get('vendor_id', platform.processor() or 'unknown'),
            'model': fields.get('model name', 'unknown'), 'isa': isa, 'flags': flags}


def same_kind(a, b):
    """Whether two identities would make the same JIT code: the same vendor, ISA flags and
    model name (a model can differ in cache sizes and scheduling models LLVM tunes for)."""
    return (a.get('vendor'), a.get('model'), a.get('flags')) == \
        (b.get('vendor'), b.get('model'), b.get('flags'))


def describe(cpu):
    return f"{cpu.get('model', 'unknown')} ({cpu.get('vendor', '?')}, {cpu.get('isa', '?')}: " \
           f"{' '.join(cpu.get('flags', [])) or 'no ISA flags recorded'})"
