let current = null;
const $ = (id) => document.getElementById(id);

async function next() {
  $('message').textContent = '';
  const t = await api('/api/annotate/next', {});
  if (t.finished) { $('task').hidden = true; $('finished').hidden = false; $('progress').textContent = 'done'; return; }
  current = t;
  $('progress').textContent = `${t.done + 1} of ${t.quota}`;
  $('source-name').textContent = t.source_name;
  $('text').value = '';
  await paintedAfterLoad($('scene'), t.image_url);
  drawBoxes($('scene'), $('overlay'), [[t.source_bbox, '#00bcd4', 3], [t.target_bbox, '#ff00dd', 3]]);
  $('scene').dataset.ready = String(t.assignment_id);
  $('task').hidden = false;
  $('text').focus();
}

// Submit and skip both finish the current task, then load the next one.
async function finish(path, fields) {
  if (!current) return;
  try {
    await api(path, {assignment_id: current.assignment_id, ...fields});
    await next();
  } catch (e) { $('message').textContent = e.message; }
}
const submit = () => finish('/api/annotate/submit', {text: $('text').value});
const skip = () => finish('/api/annotate/skip', {reason: $('skip-reason').value});

$('submit').addEventListener('click', submit);
$('skip').addEventListener('click', skip);
$('text').addEventListener('keydown', (ev) => {
  if (ev.key === 'Enter' && (ev.ctrlKey || ev.metaKey)) { ev.preventDefault(); submit(); }
});
next().catch((e) => { $('progress').textContent = e.message; });
