// Canvas drawing shared by the atlas view and the fit editor.

// Starts a path through `count` points, pointAt(i) giving canvas pixels [x, y].
export function tracePath(ctx, count, pointAt, closed) {
  ctx.beginPath();
  for (let i = 0; i < count; ++i) {
    const [x, y] = pointAt(i);
    if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
  }
  if (closed) ctx.closePath();
}

// Strokes polylines given as flat [x0, y0, x1, y1, ...] arrays (closed ones carry
// `closed: true`), mapped to canvas pixels by toPixel(x, y).
export function drawCurves(ctx, curves, toPixel, width = 2, colour = '#1a1a1a') {
  ctx.lineWidth = width;
  ctx.strokeStyle = colour;
  for (const points of curves) {
    tracePath(ctx, points.length / 2, (i) => toPixel(points[2 * i], points[2 * i + 1]), points.closed);
    ctx.stroke();
  }
}
