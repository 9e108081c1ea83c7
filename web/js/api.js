// The daemon's REST API (JSON under /api/v1) and its Server-Sent Events, as the page uses them.
//
// Every request carries the bearer token kept in localStorage when one is set. A non-2xx answer
// becomes an ApiError holding the server's {"error": {"code", "message", "field"}}. The event
// stream is read with fetch (not EventSource) so that it can carry the Authorization header and
// Last-Event-ID when it reconnects.

const kBase = 'api/v1';
const kTokenKey = 'needlerl.token';

export class ApiError extends Error {
  constructor(status, code, message, field) {
    super(message);
    this.status = status;
    this.code = code;
    this.field = field || '';
  }
}

export function GetToken() {
  return localStorage.getItem(kTokenKey) || '';
}

export function SetToken(token) {
  if (token) localStorage.setItem(kTokenKey, token);
  else localStorage.removeItem(kTokenKey);
}

function Headers(extra = {}) {
  const headers = { Accept: 'application/json', ...extra };
  const token = GetToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  return headers;
}

// Turns a failed response into an ApiError, whatever its body.
async function ErrorFrom(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // Not JSON: fall through to the status text.
  }
  const error = body && body.error ? body.error : {};
  const message = error.message || `${response.status} ${response.statusText || 'error'}`;
  return new ApiError(response.status, error.code || `http_${response.status}`, message,
                      error.field);
}

// One JSON request. `path` is relative to /api/v1; `query` values that are empty are left out.
export async function Request(method, path, { query, body, headers, signal } = {}) {
  let url = `${kBase}${path}`;
  if (query) {
    const params = new URLSearchParams();
    for (const [key, value] of Object.entries(query)) {
      if (value !== undefined && value !== null && value !== '') params.set(key, String(value));
    }
    const text = params.toString();
    if (text) url += `?${text}`;
  }
  const init = { method, headers: Headers(headers), signal };
  if (body !== undefined) {
    init.body = JSON.stringify(body);
    init.headers['Content-Type'] = 'application/json';
  }
  const response = await fetch(url, init);
  if (!response.ok) throw await ErrorFrom(response);
  if (response.status === 204) return null;
  const text = await response.text();
  return text ? JSON.parse(text) : null;
}

export const Get = (path, options) => Request('GET', path, options);
export const Post = (path, body, options = {}) => Request('POST', path, { ...options, body });

// Every page of a cursor-paginated list (`next_cursor` beside the array `key`): one body with
// `key` holding all the items, in order. At most `max_pages` requests.
export async function GetAll(path, key, { query = {}, max_pages = 100, ...options } = {}) {
  const first = await Get(path, { ...options, query });
  let body = first;
  const items = Array.isArray(first?.[key]) ? [...first[key]] : [];
  for (let page = 1; body && body.next_cursor && page < max_pages; ++page) {
    body = await Get(path, { ...options, query: { ...query, cursor: body.next_cursor } });
    if (Array.isArray(body?.[key])) items.push(...body[key]);
  }
  if (!first || typeof first !== 'object' || Array.isArray(first)) return first;
  return { ...first, [key]: items, next_cursor: null };
}

// Downloads a binary resource with the token and hands it to the browser as a file.
export async function Download(path, filename) {
  const response = await fetch(`${kBase}${path}`, { headers: Headers({ Accept: '*/*' }) });
  if (!response.ok) throw await ErrorFrom(response);
  const url = URL.createObjectURL(await response.blob());
  const link = document.createElement('a');
  link.href = url;
  link.download = filename;
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

// Parses one SSE block ("event:", "data:", "id:" lines) into {event, data, id}.
function ParseEventBlock(block) {
  const event = { event: 'message', data: '', id: null };
  const data = [];
  for (const line of block.split('\n')) {
    if (!line || line.startsWith(':')) continue;
    const colon = line.indexOf(':');
    const key = colon < 0 ? line : line.slice(0, colon);
    let value = colon < 0 ? '' : line.slice(colon + 1);
    if (value.startsWith(' ')) value = value.slice(1);
    if (key === 'event') event.event = value;
    else if (key === 'data') data.push(value);
    else if (key === 'id') event.id = value;
  }
  event.data = data.join('\n');
  return event;
}

// Follows /jobs/{id}/events until close() is called, reconnecting with Last-Event-ID after a
// dropped connection. on_event receives (type, parsed JSON data or raw text, id).
// Returns {close}. on_status (optional) receives 'open' | 'retrying' | 'closed'.
export function FollowEvents(job_id, on_event, on_status = () => {}) {
  const controller = new AbortController();
  let last_id = null;
  let closed = false;

  async function ReadOnce() {
    const extra = { Accept: 'text/event-stream' };
    if (last_id !== null) extra['Last-Event-ID'] = last_id;
    const response = await fetch(`${kBase}/jobs/${job_id}/events`,
                                 { headers: Headers(extra), signal: controller.signal });
    if (!response.ok) throw await ErrorFrom(response);
    on_status('open');
    let received = false;
    const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
    let buffer = '';
    for (;;) {
      const { value, done } = await reader.read();
      if (done) return received;
      buffer += value.replace(/\r\n?/g, '\n');
      let cut;
      while ((cut = buffer.indexOf('\n\n')) >= 0) {
        const event = ParseEventBlock(buffer.slice(0, cut));
        buffer = buffer.slice(cut + 2);
        if (event.id !== null) last_id = event.id;
        if (!event.data) continue;
        received = true;
        let data = event.data;
        try {
          data = JSON.parse(event.data);
        } catch {
          // Keep the raw text.
        }
        on_event(event.event, data, event.id);
      }
    }
  }

  (async () => {
    let delay_ms = 500;
    while (!closed) {
      try {
        // A stream that ended after sending something is picked up again at once.
        if (await ReadOnce()) delay_ms = 250;
      } catch (error) {
        if (closed) break;
        if (error instanceof ApiError && error.status >= 400 && error.status < 500) {
          on_status('closed');
          return;
        }
      }
      if (closed) break;
      on_status('retrying');
      await new Promise((resolve) => setTimeout(resolve, delay_ms));
      delay_ms = Math.min(delay_ms * 2, 10000);
    }
    on_status('closed');
  })();

  return {
    close() {
      closed = true;
      controller.abort();
    },
  };
}
