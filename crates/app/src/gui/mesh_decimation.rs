//! Fewer triangles for the viewport's bone meshes: vertex clustering on a grid (Rossignac &
//! Borrel 1993). Every vertex moves to the mean of the vertices in its grid cell; triangles whose
//! corners fall into fewer than three cells vanish, and duplicates are dropped. On a software
//! rasterizer each triangle costs its setup however few pixels it covers, and gait2392's spine
//! and ribs alone have ~15 000 triangles for a few hundred pixels of screen.

use std::collections::HashMap;

use glam::DVec3;

/// Clusters `positions` on a grid of `cell` (same units; `cell <= 0` keeps everything) and
/// returns the new positions and triangles (orientation kept).
pub fn cluster_vertices(positions: &[DVec3], triangles: &[[u32; 3]], cell: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    if cell.is_nan() || cell <= 0.0 {
        let kept = triangles
            .iter()
            .copied()
            .filter(|t| t.iter().all(|&i| (i as usize) < positions.len()))
            .collect();
        return (positions.to_vec(), kept);
    }
    let mut cluster_of_cell: HashMap<[i32; 3], u32> = HashMap::new();
    let mut sums: Vec<(DVec3, u32)> = Vec::new();
    let cluster: Vec<u32> = positions
        .iter()
        .map(|p| {
            // Saturating casts: a stray far point lands in an edge cell, it does not panic.
            let key = (*p / cell).floor().to_array().map(|c| c as i32);
            let id = *cluster_of_cell.entry(key).or_insert_with(|| {
                sums.push((DVec3::ZERO, 0));
                (sums.len() - 1) as u32
            });
            let s = &mut sums[id as usize];
            s.0 += *p;
            s.1 += 1;
            id
        })
        .collect();
    let new_positions = sums.iter().map(|(sum, n)| *sum / f64::from((*n).max(1))).collect();
    let mut seen = std::collections::HashSet::new();
    let mut new_triangles = Vec::new();
    for t in triangles {
        let [Some(a), Some(b), Some(c)] = t.map(|i| cluster.get(i as usize).copied()) else {
            continue;
        };
        if a == b || b == c || a == c {
            continue;
        }
        // The same triangle in the same orientation, whichever corner it starts at.
        let canonical = if a < b && a < c {
            [a, b, c]
        } else if b < c {
            [b, c, a]
        } else {
            [c, a, b]
        };
        if seen.insert(canonical) {
            new_triangles.push([a, b, c]);
        }
    }
    (new_positions, new_triangles)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grid of `n`×`n` quads on the unit square, two triangles each.
    fn sheet(n: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                p.push(DVec3::new(
                    f64::from(i) / f64::from(n),
                    f64::from(j) / f64::from(n),
                    0.0,
                ));
            }
        }
        let mut t = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let k = j * (n + 1) + i;
                t.push([k, k + 1, k + n + 2]);
                t.push([k, k + n + 2, k + n + 1]);
            }
        }
        (p, t)
    }

    #[test]
    fn a_fine_sheet_clusters_to_a_coarse_one_facing_the_same_way() {
        let (p, t) = sheet(40);
        let (q, u) = cluster_vertices(&p, &t, 0.1);
        assert!(u.len() < t.len() / 10, "{} triangles left of {}", u.len(), t.len());
        assert!(u.len() >= 100, "the sheet is still covered: {}", u.len());
        assert!(q.len() <= 11 * 11 + 11);
        for tri in &u {
            let [a, b, c] = tri.map(|i| q[i as usize]);
            assert!((b - a).cross(c - a).z > 0.0, "orientation kept");
        }
        // Corners stay within a cell of where they were.
        let lo = q.iter().fold(DVec3::splat(f64::MAX), |m, v| m.min(*v));
        assert!(lo.x < 0.1 && lo.y < 0.1);
    }

    #[test]
    fn no_cell_keeps_everything_and_bad_indices_are_dropped() {
        let (p, mut t) = sheet(2);
        t.push([0, 1, 99]);
        let (q, u) = cluster_vertices(&p, &t, 0.0);
        assert_eq!(q, p);
        assert_eq!(u.len(), t.len() - 1);
        let (_, u) = cluster_vertices(&p, &t, 0.01);
        assert_eq!(u.len(), t.len() - 1);
    }
}
