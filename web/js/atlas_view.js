// Draws an atlas mesh (from GET /api/sections/S/mesh) on a canvas and finds the quad under
// a pointer. Atlas coordinates are micrometres with y up; the canvas has y down.
import { drawCurves, tracePath } from './draw.js';

export const LEVEL_GREY = { high: '#111111', medium: '#666666', low: '#bbbbbb', none: '#ffffff' };

// Maps atlas (x, y up) to canvas pixels (y down), fitting `bounds` with a margin.
export function frameFor(vertices, width, height, margin = 12) {
  let minX = Infinity, minY = Infinity, maxX = -Infinity, maxY = -Infinity;
  for (let i = 0; i < vertices.length; i += 2) {
    minX = Math.min(minX, vertices[i]); maxX = Math.max(maxX, vertices[i]);
    minY = Math.min(minY, vertices[i + 1]); maxY = Math.max(maxY, vertices[i + 1]);
  }
  const scale = Math.min((width - 2 * margin) / (maxX - minX), (height - 2 * margin) / (maxY - minY));
  return {
    toPixel: (x, y) => [margin + (x - minX) * scale, margin + (maxY - y) * scale],
    toAtlas: (px, py) => [minX + (px - margin) / scale, maxY - (py - margin) / scale],
  };
}

function quadPath(ctx, mesh, frame, q) {
  const v = mesh.vertices, c = mesh.quads;
  tracePath(ctx, 4, (i) => frame.toPixel(v[2 * c[4 * q + i]], v[2 * c[4 * q + i] + 1]), true);
}

// Draws per-quad average expression (0 none .. 3 high; null: no cells) in greys.
export function drawExpressionMap(canvas, mesh, average) {
  const ctx = canvas.getContext('2d');
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const frame = frameFor(mesh.vertices, canvas.width, canvas.height, 4);
  for (let q = 0; q < mesh.quad_regions.length; ++q) {
    const a = average[q];
    const grey = a === null || a === undefined ? null : Math.round(255 * (1 - Math.min(Math.max(a, 0), 3) / 3));
    ctx.fillStyle = grey === null ? '#e6eefa' : `rgb(${grey},${grey},${grey})`;
    quadPath(ctx, mesh, frame, q);
    ctx.fill();
  }
  drawCurves(ctx, mesh.curves.map(curvePoints), frame.toPixel, 1, '#c03030');
}

function curvePoints(curve) {
  const points = curve.points.slice();
  points.closed = curve.closed;
  return points;
}

function pointInQuad(v, c, q, x, y) {
  // Convex or not, a quad contains the point when the crossing count is odd.
  let inside = false;
  for (let i = 0, j = 3; i < 4; j = i++) {
    const a = c[4 * q + i], b = c[4 * q + j];
    const xi = v[2 * a], yi = v[2 * a + 1], xj = v[2 * b], yj = v[2 * b + 1];
    if ((yi > y) !== (yj > y) && x < ((xj - xi) * (y - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}

export class AtlasView {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.mesh = null;
  }

  setMesh(mesh, regionsById) {
    this.mesh = mesh;
    this.regionsById = regionsById;
    this.frame = frameFor(mesh.vertices, this.canvas.width, this.canvas.height);
    this.curves = mesh.curves.map(curvePoints);
    this.buildIndex();
  }

  // Buckets quads by bounding box on a grid so that a pointer test looks at a few quads.
  buildIndex() {
    const { vertices: v, quads: c } = this.mesh;
    const n = this.mesh.quad_regions.length;
    this.cells = 64;
    this.buckets = Array.from({ length: this.cells * this.cells }, () => []);
    for (let q = 0; q < n; ++q) {
      let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
      for (let i = 0; i < 4; ++i) {
        const [px, py] = this.frame.toPixel(v[2 * c[4 * q + i]], v[2 * c[4 * q + i] + 1]);
        x0 = Math.min(x0, px); x1 = Math.max(x1, px); y0 = Math.min(y0, py); y1 = Math.max(y1, py);
      }
      const [i0, j0] = this.cellOf(x0, y0), [i1, j1] = this.cellOf(x1, y1);
      for (let j = j0; j <= j1; ++j) for (let i = i0; i <= i1; ++i) this.buckets[j * this.cells + i].push(q);
    }
  }

  cellOf(px, py) {
    const clamp = (t) => Math.min(this.cells - 1, Math.max(0, Math.floor(t)));
    return [clamp((px / this.canvas.width) * this.cells), clamp((py / this.canvas.height) * this.cells)];
  }

  // The quad under canvas pixel (px, py), or -1.
  quadAtPixel(px, py) {
    if (!this.mesh) return -1;
    const [i, j] = this.cellOf(px, py);
    const [x, y] = this.frame.toAtlas(px, py);
    for (const q of this.buckets[j * this.cells + i])
      if (pointInQuad(this.mesh.vertices, this.mesh.quads, q, x, y)) return q;
    return -1;
  }

  // Canvas pixel of the centroid of quad q (for tests and labels).
  quadCentre(q) {
    const { vertices: v, quads: c } = this.mesh;
    let x = 0, y = 0;
    for (let i = 0; i < 4; ++i) { x += v[2 * c[4 * q + i]] / 4; y += v[2 * c[4 * q + i] + 1] / 4; }
    return this.frame.toPixel(x, y);
  }

  // selected: Set of region ids (empty: all shown fully); painted: Map quad -> level name.
  draw(selected, painted) {
    const { ctx, mesh } = this;
    ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
    const n = mesh.quad_regions.length;
    const outline = n <= 20000;
    ctx.lineWidth = 0.5;
    ctx.strokeStyle = 'rgba(0,0,0,0.25)';
    for (let q = 0; q < n; ++q) {
      const region = mesh.quad_regions[q];
      const level = painted.get(q);
      ctx.globalAlpha = level || selected.size === 0 || selected.has(region) ? 1 : 0.3;
      ctx.fillStyle = level ? LEVEL_GREY[level] : (this.regionsById.get(region) || { color: '#808080' }).color;
      quadPath(ctx, mesh, this.frame, q);
      ctx.fill();
      if (outline) ctx.stroke();
    }
    ctx.globalAlpha = 1;
    drawCurves(ctx, this.curves, this.frame.toPixel);
  }
}
