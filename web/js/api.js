// Calls to the JSON API (docs/http_api.md). Every error answer carries {"error": "..."}.
export class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

async function parse(response) {
  const text = await response.text();
  let body = null;
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    throw new ApiError(response.status, `HTTP ${response.status}: not JSON`);
  }
  if (!response.ok) throw new ApiError(response.status, (body && body.error) || `HTTP ${response.status}`);
  return body;
}

export async function getJson(url) {
  return parse(await fetch(url));
}

export async function sendJson(method, url, body, token) {
  const headers = { 'Content-Type': 'application/json' };
  if (token) headers.Authorization = `Bearer ${token}`;
  return parse(await fetch(url, { method, headers, body: JSON.stringify(body) }));
}
