// The page's state and its one way to call the server (every other module imports these).

export const $ = (id) => document.getElementById(id);
export const SIDE_NAME = { left: "A", right: "B" };
export const SPEEDS = [0.25, 0.5, 1, 1.5, 2];
export const VIEWPOINTS = [["front", "Front", "1"], ["side", "Side", "2"], ["top", "Top", "3"], ["three_quarter", "3/4", "4"], ["follow", "Follow", "5"]];
export const TOKEN_KEY = "motionscope.token";
export const OUTBOX_KEY = "motionscope.outbox";
export const DRAFT_KEY = (id) => `motionscope.draft.${id}`;

export const S = {
  onConnection: () => {},  // set by app.js: the server answered (true) or could not be reached (false)
  token: null, session: null, index: 0, trial: null, views: {}, motions: {},
  time: 0, duration: 0, playing: true, speed: 2, lastTick: 0,
  form: {}, preference: null, focusSide: "left", focusField: 0, activeView: "left", linked: true,
  viewpoint: { left: "three_quarter", right: "three_quarter" }, shownAt: 0, startedAt: null,
  retryDelay: 2000, retryTimer: null, online: true, stage: null, skeleton: false,
  motionCache: new Map(), trialCache: new Map(), bodyCache: new Map(), cameraCache: new Map(), cameras: null, loading: false, metrics: { trialLoadMs: [], trialLoad: [] },
};

export class ApiError extends Error {
  constructor(status, reason) { super(reason); this.status = status; }
}
// The server looked at the rating and will never take it as it is (a 4xx other than a lost
// sign-in or a timeout). Anything else (unreachable, 5xx: the store busy or failing) is kept
// in the outbox and sent again.
export const refusedForGood = (err) => err instanceof ApiError && err.status >= 400 && err.status < 500
  && ![401, 408, 429].includes(err.status);

export async function api(path, options = {}, token = S.token) {
  let response;
  try {
    response = await fetch(path, { ...options, headers: { ...(options.headers || {}), Authorization: `Bearer ${token}` } });
  } catch (err) {
    S.onConnection(false);
    throw err;  // network: the server is unreachable
  }
  S.onConnection(true);
  if (!response.ok) {
    let reason = response.statusText;
    try { reason = (await response.json()).error || reason; } catch (_) { /* not JSON */ }
    throw new ApiError(response.status, reason);
  }
  return response;
}

