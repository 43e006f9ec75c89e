#version 430 core
// Inspector, picking: the entity id of the nearest surface (0 where nothing is drawn), into an
// R32UI target that engine/inspector/picking.py reads one pixel of.

flat in uint v_id;
out uint out_id;

void main() {
    out_id = v_id;
}
