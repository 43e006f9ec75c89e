// 3 x 3 tent filter of bilinear taps (Jimenez 2014, slide 161: the upsampling of the bloom
// chain): weights 1 2 1 / 2 4 2 / 1 2 1, over 16, `step` apart in uv, from level `level`.
vec3 tent(sampler2D source, vec2 uv, vec2 step, float level) {
    vec3 sum = textureLod(source, uv, level).rgb * 4.0;
    sum += textureLod(source, uv + vec2(-step.x, 0.0), level).rgb * 2.0;
    sum += textureLod(source, uv + vec2(step.x, 0.0), level).rgb * 2.0;
    sum += textureLod(source, uv + vec2(0.0, -step.y), level).rgb * 2.0;
    sum += textureLod(source, uv + vec2(0.0, step.y), level).rgb * 2.0;
    sum += textureLod(source, uv + vec2(-step.x, -step.y), level).rgb;
    sum += textureLod(source, uv + vec2(step.x, -step.y), level).rgb;
    sum += textureLod(source, uv + vec2(-step.x, step.y), level).rgb;
    sum += textureLod(source, uv + vec2(step.x, step.y), level).rgb;
    return sum / 16.0;
}
