// Shared numeric constants. Include-once: any file may include this.

// pi to float precision.
#define PI 3.14159265358979
// Largest finite IEEE 754 binary16 value: what an RGBA16F target can hold without turning into Inf.
#define HALF_MAX 65504.0
