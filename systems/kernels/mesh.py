"""Kernels of the triangle-mesh walls: the closest point of a triangle, the
sphere-mesh contacts of ContactForce and the rigid motion of MeshMotion
(systems/contact_force.py)."""

from __future__ import annotations

import math

import numba
import numpy as np

from viscobond.systems.kernels.contact_laws import _contact_velocity, contact_pair

#: region codes of :func:`closest_point`
FACE = 0
#: edges 01, 12, 20 are 1, 2, 3; corners 0, 1, 2 are 4, 5, 6
EDGE, CORNER = 1, 4


@numba.njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@numba.njit(cache=True)
def closest_point(x, v, out):
    """The point of the triangle with corners ``v`` (3, 3) [m] closest to
    ``x`` (3,) [m], written to ``out`` (3,); returns its region: 0 inside the
    face, 1, 2, 3 on the edges 01, 12, 20, 4, 5, 6 at the corners 0, 1, 2.
    Ericson, Real-Time Collision Detection (2005), 5.1.5 (Voronoi regions
    tested by dot products, no square roots; a point on a region's boundary
    goes to the lower-dimensional feature)."""
    ab0, ab1, ab2 = v[1, 0] - v[0, 0], v[1, 1] - v[0, 1], v[1, 2] - v[0, 2]
    ac0, ac1, ac2 = v[2, 0] - v[0, 0], v[2, 1] - v[0, 1], v[2, 2] - v[0, 2]
    ap0, ap1, ap2 = x[0] - v[0, 0], x[1] - v[0, 1], x[2] - v[0, 2]
    d1 = ab0 * ap0 + ab1 * ap1 + ab2 * ap2
    d2 = ac0 * ap0 + ac1 * ap1 + ac2 * ap2
    if d1 <= 0.0 and d2 <= 0.0:
        for d in range(3):
            out[d] = v[0, d]
        return CORNER
    bp0, bp1, bp2 = x[0] - v[1, 0], x[1] - v[1, 1], x[2] - v[1, 2]
    d3 = ab0 * bp0 + ab1 * bp1 + ab2 * bp2
    d4 = ac0 * bp0 + ac1 * bp1 + ac2 * bp2
    if d3 >= 0.0 and d4 <= d3:
        for d in range(3):
            out[d] = v[1, d]
        return CORNER + 1
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        s = d1 / (d1 - d3)
        for d in range(3):
            out[d] = v[0, d] + s * (v[1, d] - v[0, d])
        return EDGE
    cp0, cp1, cp2 = x[0] - v[2, 0], x[1] - v[2, 1], x[2] - v[2, 2]
    d5 = ab0 * cp0 + ab1 * cp1 + ab2 * cp2
    d6 = ac0 * cp0 + ac1 * cp1 + ac2 * cp2
    if d6 >= 0.0 and d5 <= d6:
        for d in range(3):
            out[d] = v[2, d]
        return CORNER + 2
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        s = d2 / (d2 - d6)
        for d in range(3):
            out[d] = v[0, d] + s * (v[2, d] - v[0, d])
        return EDGE + 2
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        for d in range(3):
            out[d] = v[1, d] + s * (v[2, d] - v[1, d])
        return EDGE + 1
    scale = 1.0 / (va + vb + vc)
    s, u = vb * scale, vc * scale
    for d in range(3):
        out[d] = v[0, d] + s * (v[1, d] - v[0, d]) + u * (v[2, d] - v[0, d])
    return FACE


@numba.njit(cache=True)
def _face_normal(v, out):
    """Unit normal (01 x 02) / |01 x 02| of the triangle ``v`` (3, 3) into ``out``."""
    a0, a1, a2 = v[1, 0] - v[0, 0], v[1, 1] - v[0, 1], v[1, 2] - v[0, 2]
    b0, b1, b2 = v[2, 0] - v[0, 0], v[2, 1] - v[0, 1], v[2, 2] - v[0, 2]
    out[0] = a1 * b2 - a2 * b1
    out[1] = a2 * b0 - a0 * b2
    out[2] = a0 * b1 - a1 * b0
    size = math.sqrt(_dot(out, out))
    for d in range(3):
        out[d] /= size


@numba.njit(cache=True)
def triangle_gap(x, v, work):
    """Distance [m] from ``x`` (3,) to the triangle ``v`` (3, 3); ``work``
    (3,) scratch."""
    closest_point(x, v, work)
    s = 0.0
    for d in range(3):
        e = work[d] - x[d]
        s += e * e
    return math.sqrt(s)


@numba.njit(cache=True)
def _contact_geometry(x, v, point, normal):
    """(region, distance [m]) of sphere centre ``x`` and triangle ``v``:
    ``point`` the closest point, ``normal`` the unit vector from ``x``
    towards it. On the face the distance and normal are the plane's
    ((x - v0) . n_f exactly, as a plane wall computes them); on an edge or a
    corner, those of the point (the face normal where x lies on it)."""
    region = closest_point(x, v, point)
    _face_normal(v, normal)
    if region == FACE:
        h = (x[0] - v[0, 0]) * normal[0] + (x[1] - v[0, 1]) * normal[1] + (
            x[2] - v[0, 2]) * normal[2]
        if h > 0.0:
            for d in range(3):
                normal[d] = -normal[d]
        return region, abs(h)
    s = 0.0
    for d in range(3):
        e = point[d] - x[d]
        s += e * e
    dist = math.sqrt(s)
    if dist > 0.0:
        for d in range(3):
            normal[d] = (point[d] - x[d]) / dist
    return region, dist


@numba.njit(cache=True, inline="always")
def _has_feature(ids, region, a, b):
    """Whether the triangle of corner ``ids`` (3,) holds the edge (a, b)
    (region an edge) or the corner a (region a corner)."""
    if region < CORNER:
        return (ids[0] == a or ids[1] == a or ids[2] == a) and (
            ids[0] == b or ids[1] == b or ids[2] == b)
    return ids[0] == a or ids[1] == a or ids[2] == a


@numba.njit(cache=True)
def mesh_contacts(position, velocity, angular_velocity, radius, mass, origin, mesh_velocity,
                  mesh_omega, tri_mesh, vertices, vertex_id, particle, triangle, spring,
                  overlap, pair_force, feature, point, force, torque, mesh_force, mesh_torque,
                  dt, kind, k_n, k_t, damping, friction, rolling):
    """All sphere-mesh contacts of the candidate list; the mesh is rigid, of
    infinite mass and of the particles' material (R* = r, m* = m), as a
    plane wall.

    Which rows touch: of the rows of one particle (consecutive: the list is
    sorted by particle), each with the closest point c of its triangle,

    1. a row whose triangle is farther than the radius does not touch;
    2. a row whose c lies on an edge or a corner touches only if c is a
       local minimum of the distance to the whole mesh: every listed triangle
       of that mesh holding the edge (or corner) has its closest point at c
       too (within 1e-9 r). Otherwise a neighbour reaches closer, and the
       contact is that neighbour's (a sphere over a face near its edge
       touches the face, not the next triangle's edge; nor the edges of a fan
       around a corner);
    3. rows of one mesh with the same c (within 1e-9 r: two triangles' shared
       edge or corner, or a face and an edge at their common boundary) are
       one contact: the row that touched in the last step is kept, else a
       face, else the first.

    So a sphere on a face, on the edge of two triangles (convex, concave or
    flat) or on a corner touches once, with the distance and normal of the
    plane, the line or the point; two faces of a concave corner are two
    contacts. A row that starts touching takes over the tangential spring
    of a row of the same mesh that stopped (the nearest within r of its
    point), so the history follows a sphere sliding across edges.

    The surface velocity at the contact point q = x + (r - d/2) n is
    V + W x (q - origin). Forces go to the particles; the reaction to
    ``mesh_force`` and its moment about origin to ``mesh_torque`` (minus
    the particle's moment about origin, (x - origin) x f + t, exactly).

    position, velocity, angular_velocity : (n, 3) float64 [m, m/s, rad/s]
    radius, mass : (n,) float64 [m, kg]
    origin, mesh_velocity, mesh_omega : (nm, 3) [m, m/s, rad/s]
    tri_mesh : (nt,) int64; vertices : (nt, 3, 3) [m]; vertex_id : (nt, 3) int64
    particle, triangle : (nc,) int64, sorted by particle
    spring : (nc, 3) [N] history, updated; overlap (nc,) [m], pair_force
    (nc, 3) [N] (on the particle), feature (nc,) int64 (region, -1 not
    touching), point (nc, 3) [m] (closest point): out
    force, torque : (n, 3), += ; mesh_force, mesh_torque : (nm, 3), +=
    dt, kind, k_n, k_t, damping, friction, rolling : as particle_contacts.
    Serial: race-free and deterministic.
    """
    nc = particle.shape[0]
    most = 0
    s = 0
    while s < nc:
        e = s + 1
        while e < nc and particle[e] == particle[s]:
            e += 1
        most = max(most, e - s)
        s = e
    cp = np.empty((most, 3))
    normal = np.empty((most, 3))
    dist = np.empty(most)
    region = np.empty(most, dtype=np.int64)
    keep = np.empty(most, dtype=np.bool_)
    was = np.empty(most, dtype=np.bool_)
    given = np.empty(most, dtype=np.bool_)
    v_rel = np.empty(3)
    f = np.empty(3)
    t_i = np.empty(3)
    t_j = np.empty(3)
    arm = np.empty(3)
    surface = np.empty(3)
    centre = np.empty(3)
    s = 0
    while s < nc:
        p = particle[s]
        e = s + 1
        while e < nc and particle[e] == p:
            e += 1
        m = e - s
        r = radius[p]
        tol = 1e-9 * r
        for d in range(3):  # a writable copy: the search's gap kernel takes the same types
            centre[d] = position[p, d]
        for k in range(m):
            row = s + k
            region[k], dist[k] = _contact_geometry(centre, vertices[triangle[row]], cp[k],
                                                   normal[k])
            keep[k] = dist[k] < r
            was[k] = feature[row] >= 0
            given[k] = False
        for k in range(m):  # 2. an edge or corner touches where it is a local minimum
            if not keep[k] or region[k] == FACE:
                continue
            t = triangle[s + k]
            if region[k] < CORNER:
                a = vertex_id[t, region[k] - EDGE]
                b = vertex_id[t, region[k] % 3]
            else:
                a = b = vertex_id[t, region[k] - CORNER]
            for q in range(m):
                u = triangle[s + q]
                if q == k or tri_mesh[u] != tri_mesh[t] or not _has_feature(
                        vertex_id[u], region[k], a, b):
                    continue
                gap = 0.0
                for d in range(3):
                    gap += (cp[q, d] - cp[k, d]) ** 2
                if gap > tol * tol:
                    keep[k] = False
                    break
        for k in range(m):  # 3. one contact per point
            if not keep[k]:
                continue
            for q in range(k + 1, m):
                if not keep[q] or tri_mesh[triangle[s + q]] != tri_mesh[triangle[s + k]]:
                    continue
                gap = 0.0
                for d in range(3):
                    gap += (cp[q, d] - cp[k, d]) ** 2
                if gap > tol * tol:
                    continue
                if was[q] != was[k]:
                    later = was[q]
                else:
                    later = region[q] == FACE and region[k] != FACE
                if later:
                    keep[k] = False
                    break
                keep[q] = False
        for k in range(m):  # a new contact takes over the spring of one that ended
            if not keep[k] or was[k]:
                continue
            best, near = -1, r * r
            for q in range(m):
                if keep[q] or not was[q] or given[q] or (
                        tri_mesh[triangle[s + q]] != tri_mesh[triangle[s + k]]):
                    continue
                gap = 0.0
                for d in range(3):
                    gap += (point[s + q, d] - cp[k, d]) ** 2
                if gap <= near:
                    best, near = q, gap
            if best >= 0:
                given[best] = True
                for d in range(3):
                    spring[s + k, d] = spring[s + best, d]
        for k in range(m):
            row = s + k
            delta = r - dist[k]
            overlap[row] = delta
            if not keep[k]:
                feature[row] = -1
                for d in range(3):
                    spring[row, d] = 0.0
                    pair_force[row, d] = 0.0
                continue
            feature[row] = region[k]
            w = tri_mesh[triangle[row]]
            n = normal[k]
            lp = r - 0.5 * delta
            for d in range(3):
                point[row, d] = cp[k, d]
                arm[d] = position[p, d] + lp * n[d] - origin[w, d]
            # the surface velocity at the contact point, V + W x arm
            ox, oy, oz = mesh_omega[w, 0], mesh_omega[w, 1], mesh_omega[w, 2]
            surface[0] = mesh_velocity[w, 0] + oy * arm[2] - oz * arm[1]
            surface[1] = mesh_velocity[w, 1] + oz * arm[0] - ox * arm[2]
            surface[2] = mesh_velocity[w, 2] + ox * arm[1] - oy * arm[0]
            _contact_velocity(surface, mesh_omega[w], 0.0, velocity[p], angular_velocity[p], lp, n,
                              v_rel)
            contact_pair(n, delta, v_rel, angular_velocity[p], mesh_omega[w], lp, 0.0, mass[p],
                         r, spring[row], dt, kind, k_n, k_t, damping, friction, rolling, f,
                         t_i, t_j)
            for d in range(3):
                arm[d] = position[p, d] - origin[w, d]
                pair_force[row, d] = f[d]
                force[p, d] += f[d]
                torque[p, d] += t_i[d]
                mesh_force[w, d] -= f[d]
            mesh_torque[w, 0] -= arm[1] * f[2] - arm[2] * f[1] + t_i[0]
            mesh_torque[w, 1] -= arm[2] * f[0] - arm[0] * f[2] + t_i[1]
            mesh_torque[w, 2] -= arm[0] * f[1] - arm[1] * f[0] + t_i[2]
        s = e


@numba.njit(cache=True)
def mesh_motion(dt, origin, velocity, omega, tri_mesh, vertices):
    """Move every mesh rigidly over ``dt`` [s]: turn its vertices by the
    exact rotation of angle |W| dt about the axis W through ``origin``
    (Rodrigues, 1 - cos as 2 sin^2 of the half angle), then translate them
    and ``origin`` by V dt.

    origin, velocity, omega : (nm, 3) [m, m/s, rad/s]; origin updated
    tri_mesh : (nt,) int64; vertices : (nt, 3, 3) [m], updated
    """
    nm = origin.shape[0]
    rot = np.empty((nm, 3, 3))
    for w in range(nm):
        size = math.sqrt(_dot(omega[w], omega[w]))
        angle = size * dt
        c, s = math.cos(angle), math.sin(angle)
        vers = 2.0 * math.sin(0.5 * angle) ** 2
        k0, k1, k2 = 0.0, 0.0, 0.0
        if size > 0.0:
            k0, k1, k2 = omega[w, 0] / size, omega[w, 1] / size, omega[w, 2] / size
        rot[w, 0, 0] = c + vers * k0 * k0
        rot[w, 0, 1] = vers * k0 * k1 - s * k2
        rot[w, 0, 2] = vers * k0 * k2 + s * k1
        rot[w, 1, 0] = vers * k1 * k0 + s * k2
        rot[w, 1, 1] = c + vers * k1 * k1
        rot[w, 1, 2] = vers * k1 * k2 - s * k0
        rot[w, 2, 0] = vers * k2 * k0 - s * k1
        rot[w, 2, 1] = vers * k2 * k1 + s * k0
        rot[w, 2, 2] = c + vers * k2 * k2
    y = np.empty(3)
    for t in range(tri_mesh.shape[0]):
        w = tri_mesh[t]
        for corner in range(3):
            for d in range(3):
                y[d] = vertices[t, corner, d] - origin[w, d]
            for d in range(3):
                vertices[t, corner, d] = (origin[w, d] + rot[w, d, 0] * y[0] + rot[w, d, 1] * y[1]
                                          + rot[w, d, 2] * y[2] + velocity[w, d] * dt)
    for w in range(nm):
        for d in range(3):
            origin[w, d] += velocity[w, d] * dt
