// Signing in by link: a link's token replaces the one this browser keeps only when it signs
// in as the same rater, the kept one is no longer valid, or the rater says so.
import { $, ApiError, S, TOKEN_KEY, api } from "./state.js";

// Who a token signs in as: {rater, study}, or null when the server says it is not valid.
async function whoIs(token) {
  try {
    const s = await (await api("/api/session", {}, token)).json();
    return { rater: s.rater, study: s.study.name };
  } catch (err) {
    if (err instanceof ApiError && err.status === 401) return null;
    throw err;
  }
}

// A link's token replaces the one this browser keeps only when that signs in as the same
// rater, is no longer valid, or the rater says so: opening someone else's link never
// silently makes every tab of this browser rate as them.
export async function takeLinkToken() {
  const hash = new URLSearchParams(location.hash.slice(1));
  const link = hash.get("t");
  if (!link) return;
  history.replaceState(null, "", location.pathname + location.search);  // the token leaves the address bar
  const kept = localStorage.getItem(TOKEN_KEY);
  if (!kept || kept === link) { localStorage.setItem(TOKEN_KEY, link); return; }
  const [mine, theirs] = await Promise.all([whoIs(kept), whoIs(link)]);
  if (!theirs) {  // a link that is not valid leaves the kept sign-in alone, and says so
    S.badLink = true;
    return;
  }
  if (!mine || (mine.rater === theirs.rater && mine.study === theirs.study)) { localStorage.setItem(TOKEN_KEY, link); return; }
  const who = (w) => `${w.rater} (study “${w.study}”)`;
  $("switch-text").textContent = `This link signs in as ${who(theirs)}. This browser is signed in as ${who(mine)}.`;
  $("switch-to").textContent = `Switch to ${theirs.rater}`;
  $("switch-stay").textContent = `Stay as ${mine.rater}`;
  $("switch").hidden = false;
  const choice = await new Promise((resolve) => {
    $("switch-to").onclick = () => resolve(true);
    $("switch-stay").onclick = () => resolve(false);
  });
  $("switch").hidden = true;
  if (choice) localStorage.setItem(TOKEN_KEY, link);
}

