// Thin client of the spreadsense REST API (GET /api/openapi.json describes it).

export class ApiError extends Error {
  constructor(status, body) {
    const e = body && body.error ? body.error : { code: `http_${status}`, message: `HTTP ${status}` };
    super(e.field ? `${e.message} (field ${e.field})` : e.message);
    this.status = status;
    this.code = e.code;
    this.field = e.field;
  }
}

export const token = {
  get: () => sessionStorage.getItem('spreadsense-token') || '',
  set: (v) => sessionStorage.setItem('spreadsense-token', v),
};

async function parse(res) {
  const text = await res.text();
  let body = null;
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    body = null;
  }
  if (!res.ok) throw new ApiError(res.status, body);
  return body;
}

export async function getJSON(path) {
  return parse(await fetch(path, { headers: { Accept: 'application/json' } }));
}

// `body` is sent as given when it is a string (so a hand-edited campaign reaches the server's
// validation unchanged), else as JSON.
export async function postJSON(path, body) {
  const headers = { 'Content-Type': 'application/json', Accept: 'application/json' };
  if (token.get()) headers.Authorization = `Bearer ${token.get()}`;
  const payload = typeof body === 'string' ? body : JSON.stringify(body ?? {});
  return parse(await fetch(path, { method: 'POST', headers, body: payload }));
}

// The designs by name, in the design registry's order (GET /api/designs): each one's fields for
// the submit form and the figures its campaigns get. Asked once: they do not change while the
// server runs (a failed request is asked again next time).
let designsRequest = null;
export function designsByName() {
  if (!designsRequest) {
    designsRequest = getJSON('api/designs').then((list) => new Map(list.map((d) => [d.name, d])));
    designsRequest.catch(() => { designsRequest = null; });
  }
  return designsRequest;
}
