#version 430 core
// Shadow pass, fragment stage: nothing to write but depth.

void main() {
}
