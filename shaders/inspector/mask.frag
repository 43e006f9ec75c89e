#version 430 core
// Inspector, selection mask: 1 where the selected entity covers the pixel (its whole silhouette,
// hidden parts included, as Blender and Unity outline a selection).

flat in uint v_id;
out float out_mask;

void main() {
    out_mask = 1.0;
}
