// The particle level's side of the cell multigrid's transfers: the
// finest level's cell count, the lowest row class that is an unknown, and
// the scale of the correction prolonged onto the particles.
// Mirrors `linalg::multigrid::TransferUniform`.

struct Transfer {
    n_cells: u32,
    free_row: u32,
    scale: f32,
}
