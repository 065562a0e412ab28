#version 460
// Self-test kernel: each invocation runs `iterations` steps of an integer hash and adds the
// result into a storage buffer. Used to give timestamp regions a known, scalable amount of work
// and to create a write-after-write dependency for the synchronisation-validation test.

layout(local_size_x = 64) in;

layout(set = 0, binding = 0, std430) buffer Accumulator {
    uint values[];
} acc;

layout(push_constant) uniform BusyworkParams {
    uint count;
    uint iterations;
} params;

uint hash(uint x) {
    x ^= x >> 16; x *= 0x7feb352du;
    x ^= x >> 15; x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= params.count) return;
    uint h = i;
    for (uint k = 0u; k < params.iterations; ++k) h = hash(h + k);
    acc.values[i] += (h & 1u) + 1u;
}
