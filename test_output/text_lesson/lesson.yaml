version: 1
meta: {title: Text, language: de}
layout:
  panels:
    - {kind: text, centre: [0, 0], size_mm: [200, 100], text_mm: 9, title_mm: 12, color: [1, 1, 0.8]}
    - {kind: counter, centre: [0, 0.075], size_mm: [200, 20], text_mm: 10}
  buttons:
    - {name: next, action: next, centre: [0.08, -0.062], size_mm: [30, 24]}
steps:
  - id: one
    title: "Zahnräder prüfen – Шестерни – Γρανάζια"
    text: |
      Ölstand prüfen: 0,5 l ± 5 %. Schrauben M5 × 12 mit 4,5 N·m anziehen.

      Проверьте зубья шестерни. Ελέγξτε τα δόντια. Ça tourne ?
