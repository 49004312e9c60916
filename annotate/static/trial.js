// The subject's trials: instructions, practice with feedback, the end of practice, scored trials.
// A click (or Enter/Space at the keyboard crosshair) sends image-pixel coordinates; the server
// decides what was hit.  Nothing on the page shows where the objects are, except the right one
// after a practice answer.
const $ = (id) => document.getElementById(id);
const GREEN = '#00c853', MARKER = '#ff9100';
let state = null, paintedAt = null, busy = false, seen = {intro: false, transition: false};
let cursor = null, keyboard = false, deadlineTimer = null;

function showScreen(name) {
  for (const id of ['intro', 'transition', 'trial']) $(id).hidden = id !== name;
}

async function show(s) {
  state = s;
  if (s.finished) { window.location = '/study/debrief'; return; }
  if (s.seconds_left !== undefined && deadlineTimer === null) {
    deadlineTimer = setTimeout(() => { window.location = '/study/debrief'; }, (s.seconds_left + 1) * 1000);
  }
  if (s.intro && !seen.intro) { seen.intro = true; showScreen('intro'); $('begin').focus(); $('begin').onclick = () => show(s); return; }
  if (s.transition && !seen.transition) {
    seen.transition = true; showScreen('transition'); $('progress').textContent = 'practice done';
    $('start-scored').focus(); $('start-scored').onclick = () => show(s); return;
  }
  showScreen('trial');
  const label = s.practice ? `practice ${s.idx + 1} of ${s.n_practice}` : `trial ${s.idx - s.n_practice + 1} of ${s.total - s.n_practice}`;
  $('progress').textContent = label;
  $('instruction').textContent = s.instruction;
  $('feedback').textContent = '';
  const img = $('scene');
  const ctx = $('overlay').getContext('2d'); ctx.clearRect(0, 0, $('overlay').width, $('overlay').height);
  paintedAt = null;
  delete img.dataset.ready;
  paintedAt = await paintedAfterLoad(img, s.image_url);
  cursor = [img.naturalWidth / 2, img.naturalHeight / 2];
  if (keyboard) { drawCursor(); $('stage').focus(); }
  img.dataset.ready = String(s.idx);  // tests and screen readers can tell the trial is live
  busy = false;
}

function drawCursor() {
  const img = $('scene'), canvas = $('overlay');
  canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
  const ctx = canvas.getContext('2d');
  const r = Math.max(6, img.naturalWidth / 40), gap = r / 3, [x, y] = cursor;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  for (const [colour, width] of [['rgba(0, 0, 0, 0.85)', 4], ['#ffffff', 2]]) {
    ctx.strokeStyle = colour; ctx.lineWidth = width;
    ctx.beginPath();
    ctx.moveTo(x - r, y); ctx.lineTo(x - gap, y); ctx.moveTo(x + gap, y); ctx.lineTo(x + r, y);
    ctx.moveTo(x, y - r); ctx.lineTo(x, y - gap); ctx.moveTo(x, y + gap); ctx.lineTo(x, y + r);
    ctx.stroke();
  }
}

function drawFeedback(fb) {
  const img = $('scene');
  drawBoxes(img, $('overlay'), []);  // sizes and clears the overlay
  const ctx = $('overlay').getContext('2d'), [x, y] = fb.click;
  const r = Math.max(5, img.naturalWidth / 60);
  for (const [colour, width] of [['rgba(0, 0, 0, 0.85)', 5], [MARKER, 3]]) {
    ctx.strokeStyle = colour; ctx.lineWidth = width;
    ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI);
    ctx.moveTo(x - r * 1.6, y); ctx.lineTo(x + r * 1.6, y); ctx.moveTo(x, y - r * 1.6); ctx.lineTo(x, y + r * 1.6);
    ctx.stroke();
  }
  // The frame goes on top: around a target smaller than the marker (a domino in a 320-pixel
  // image) the marker drawn last hid the object meant.
  strokeFrame(ctx, fb.target_bbox, GREEN, 4);
}

async function answer(x, y) {
  if (busy || paintedAt === null || !state || state.finished) return;
  busy = true;
  const rt = performance.now() - paintedAt;  // from paint; a miss does not restart the clock
  try {
    const reply = await api('/api/study/answer', {idx: state.idx, x, y, rt_ms: Math.round(rt * 10) / 10});
    if (reply.miss) { $('feedback').textContent = reply.message; busy = false; return; }
    if (reply.feedback) {
      drawFeedback(reply.feedback);
      $('feedback').textContent = reply.feedback.correct
        ? 'Correct! The object meant is framed in green; the orange marker shows where you clicked.'
        : 'Not that one: the object meant is framed in green; the orange marker shows where you clicked.';
      $('continue').hidden = false;
      $('continue').focus();
      $('continue').onclick = () => { $('continue').hidden = true; show(reply.next); };
    } else {
      await show(reply.next);
    }
  } catch (e) {
    if (e.status === 409 && /time is up/.test(e.message)) { window.location = '/study/debrief'; return; }
    $('feedback').textContent = e.message; busy = false;
  }
}

$('scene').addEventListener('pointerdown', (ev) => {
  const img = $('scene'), r = img.getBoundingClientRect();
  answer((ev.clientX - r.left) * img.naturalWidth / r.width, (ev.clientY - r.top) * img.naturalHeight / r.height);
});

const MOVES = {ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1]};
$('stage').addEventListener('keydown', (ev) => {
  if (paintedAt === null || !cursor || !$('continue').hidden) return;
  const img = $('scene');
  if (MOVES[ev.key]) {
    ev.preventDefault();
    const step = img.naturalWidth / 40 * (ev.shiftKey ? 5 : 1);
    keyboard = true;
    cursor = [Math.min(img.naturalWidth - 1, Math.max(0, cursor[0] + MOVES[ev.key][0] * step)),
              Math.min(img.naturalHeight - 1, Math.max(0, cursor[1] + MOVES[ev.key][1] * step))];
    drawCursor();
  } else if (ev.key === 'Enter' || ev.key === ' ') {
    ev.preventDefault();
    keyboard = true;
    answer(cursor[0], cursor[1]);
  }
});

api('/api/study/device', {
  viewport: [window.innerWidth, window.innerHeight], screen: [window.screen.width, window.screen.height],
  user_agent: navigator.userAgent.slice(0, 512),
}).catch(() => {});  // best effort: the trials do not depend on it
api('/api/study/state').then(show).catch((e) => { $('progress').textContent = e.message; });
