// The HTTP API as the pages use it: JSON requests carrying the access token when one is needed.

const TOKEN_KEY = "poolbot-token";

export function token() {
  const fromUrl = new URLSearchParams(location.search).get("token");
  if (fromUrl) localStorage.setItem(TOKEN_KEY, fromUrl);
  return localStorage.getItem(TOKEN_KEY) || "";
}

export function setToken(value) {
  localStorage.setItem(TOKEN_KEY, value.trim());
}

function headers(extra = {}) {
  const t = token();
  return t ? { ...extra, Authorization: `Bearer ${t}` } : extra;
}

async function answer(response) {
  const body = await response.json().catch(() => ({
    error: `http_${response.status}`, detail: response.statusText, hint: "",
  }));
  if (!response.ok) {
    const err = new Error(body.detail || response.statusText);
    err.body = body;
    err.status = response.status;
    throw err;
  }
  return body;
}

export async function getJSON(path) {
  return answer(await fetch(path, { headers: headers() }));
}

export async function post(path, body = null) {
  const init = { method: "POST", headers: headers() };
  if (body instanceof Blob) {
    init.body = body;
    init.headers["Content-Type"] = body.type || "application/octet-stream";
  } else if (body !== null) {
    init.body = JSON.stringify(body);
    init.headers["Content-Type"] = "application/json";
  }
  return answer(await fetch(path, init));
}

// The live event stream; `onEvent(event)` gets every parsed event. EventSource reconnects itself.
export function connectEvents(role, onEvent, onLink) {
  // EventSource sends no headers: the token goes in the query (the server then sets a cookie).
  const t = token();
  const auth = t ? `&token=${encodeURIComponent(t)}` : "";
  const source = new EventSource(`/api/events?role=${role}${auth}`);
  source.onmessage = (msg) => onEvent(JSON.parse(msg.data));
  source.onopen = () => onLink && onLink(true);
  source.onerror = () => onLink && onLink(false);
  return source;
}
