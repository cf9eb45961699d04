"""What a scene is: the schema and its validation, Scene and its build into the engine, the wall
types (walls/), meshing with gmsh, and the guards that keep a run finite and conservative. Imports
nothing from run/, post/, experiments/ or cli/."""
