// The technician's correction (paper sec. 3.2): drag the coarse (level-0) control points
// of a fitted mesh over its image and watch the limit crease curves follow. The curves are
// the stencils of GET /api/sections/S/curve_stencils applied to the control points, the
// same linear map the server's subdivision uses, so the preview is exact at that level.
// Control points are image pixels, y down.
import { drawCurves } from './draw.js';

export function curvesFromStencils(stencils, control) {
  return stencils.curves.map((curve) => {
    const points = [];
    for (let i = 0; i + 1 < curve.offsets.length; ++i) {
      let x = 0, y = 0;
      for (let t = curve.offsets[i]; t < curve.offsets[i + 1]; ++t) {
        const w = curve.weights[t], c = curve.columns[t];
        x += w * control[2 * c];
        y += w * control[2 * c + 1];
      }
      points.push(x, y);
    }
    points.closed = curve.closed;
    return points;
  });
}

export class FitEditor {
  constructor(canvas, onChange) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.onChange = onChange;
    this.editable = false;
    this.dragging = -1;
    canvas.addEventListener('pointerdown', (e) => this.pointerDown(e));
    canvas.addEventListener('pointermove', (e) => this.pointerMove(e));
    window.addEventListener('pointerup', () => { this.dragging = -1; });
  }

  // imageWidth: the image's width in pixels; displayWidth: the canvas width shown.
  load(stencils, controlPoints, imageWidth, imageHeight, displayWidth) {
    this.stencils = stencils;
    this.original = controlPoints.slice();
    this.control = controlPoints.slice();
    this.scale = displayWidth / imageWidth;
    this.canvas.width = Math.round(imageWidth * this.scale);
    this.canvas.height = Math.round(imageHeight * this.scale);
    this.draw();
  }

  reset() {
    this.control = this.original.slice();
    this.draw();
    this.onChange(false);
  }

  changed() {
    return this.control.some((v, i) => v !== this.original[i]);
  }

  setEditable(on) {
    this.editable = on;
    this.canvas.style.pointerEvents = on ? 'auto' : 'none';
    this.draw();
  }

  toCanvas(x, y) { return [x * this.scale, y * this.scale]; }

  // The limit crease curves of the current control points (image pixels).
  curves() { return curvesFromStencils(this.stencils, this.control); }

  // Canvas pixel of control point i (for tests).
  pointPixel(i) { return this.toCanvas(this.control[2 * i], this.control[2 * i + 1]); }

  nearest(px, py, radius = 10) {
    let best = -1, bestD = radius * radius;
    for (let i = 0; i < this.control.length / 2; ++i) {
      const [x, y] = this.pointPixel(i);
      const d = (x - px) ** 2 + (y - py) ** 2;
      if (d <= bestD) { best = i; bestD = d; }
    }
    return best;
  }

  eventPixel(e) {
    const r = this.canvas.getBoundingClientRect();
    return [e.clientX - r.left, e.clientY - r.top];
  }

  pointerDown(e) {
    if (!this.editable) return;
    this.dragging = this.nearest(...this.eventPixel(e));
  }

  pointerMove(e) {
    if (this.dragging < 0) return;
    const [px, py] = this.eventPixel(e);
    this.control[2 * this.dragging] = px / this.scale;
    this.control[2 * this.dragging + 1] = py / this.scale;
    this.draw();
    this.onChange(true);
  }

  draw() {
    const { ctx } = this;
    ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.editable) return;
    drawCurves(ctx, this.curves(), (x, y) => this.toCanvas(x, y), 2, '#00e0ff');
    ctx.fillStyle = '#ffcc00';
    for (let i = 0; i < this.control.length / 2; ++i) {
      const [x, y] = this.pointPixel(i);
      ctx.fillRect(x - 3, y - 3, 6, 6);
    }
  }
}
